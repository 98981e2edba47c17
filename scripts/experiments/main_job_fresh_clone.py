"""The README's main job as a new user runs it: a fresh clone of one commit, ``bash scripts/setup.sh``
(a new ``.venv``), then ``.venv/bin/amplify-wm run --config configs/main.yaml``, timed from the clone
to the report. Writes one JSON per run: the wall time with set-up, each stage's seconds and peak
memory (``benchmarks/bench_main_job.py``'s record), the peak RSS of the largest process, and what the
report measured, the forward model against the regression baseline on the moving points first.

    python scripts/experiments/main_job_fresh_clone.py --commit HEAD --work /tmp/fresh_main \\
        --out docs/benchmarks/main_job_fresh_clone/<commit>_run1.json

``--table`` reads such JSONs and prints the RESULTS table: one row per run, then the count of runs
within the time limit and with the forward model at least the regression.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
LIMIT_S = 18 * 60  # the main job's budget with set-up on a fresh 2-core machine


def report_numbers(run: Path) -> dict:
    """What a finished main job in ``run`` (its out_dir) measured: forward vs regression on the moving
    points, the tokenizer's reconstruction, the closed-loop success rates and the video rows."""
    fwd = json.loads((run / "forward" / "eval_forward_val.json").read_text())["moving_points"]
    tok = json.loads((run / "tokenizer" / "eval_tokenizer_val.json").read_text())
    out = {
        "forward_moving": {
            name: {k: fwd[name][k] for k in ("delta_auc", "pixel_accuracy", "mse")}
            for name in ("amplify", "amplify_argmax", "amplify_sampled", "regression", "zero_motion")
            if name in fwd  # amplify_argmax: only when the tokenizer decodes another way
        },
        "tokenizer_moving_delta_auc": tok["moving_points"]["reconstruction"]["delta_auc"],
        "decode": tok.get("decode", "argmax"),
    }
    # How fast this host ran: the forward model's training CPU seconds per step (the same work in
    # every run of one config), to set a run's wall time beside another's on a shared machine.
    log = [json.loads(line) for line in (run / "forward" / "train_log.jsonl").read_text().splitlines() if line]
    last = [r for r in log if r["split"] == "train"][-1]
    out["forward_train_cpu_s_per_step"] = last["cpu_s"] / last["step"]
    out["forward_minus_regression_delta_auc"] = (
        out["forward_moving"]["amplify"]["delta_auc"] - out["forward_moving"]["regression"]["delta_auc"]
    )
    policy = run / "policy" / "results.json"
    if policy.is_file():
        p = json.loads(policy.read_text())
        out["policy_success"] = {r["kind"]: r["mean_success"] for r in p["runs"]}
        out["policy_success"]["expert"] = p["expert"]["mean_success"]
    video = run / "video" / "eval_video_val.json"
    if video.is_file():
        v = json.loads(video.read_text())
        out["video"] = {
            row: {"psnr": v[row]["psnr"], "ssim": v[row]["ssim"]}
            for row in ("copy_first_frame", "text_only", "predicted_tokens", "true_tokens")
            if row in v
        }
    return out


def _timed(cmd: list[str], cwd: Path, log) -> float:
    t0 = time.perf_counter()
    log.write(f"$ {' '.join(cmd)}\n")
    log.flush()
    subprocess.run(cmd, cwd=cwd, check=True, stdout=log, stderr=subprocess.STDOUT, env={**os.environ})
    return round(time.perf_counter() - t0, 1)


def run_once(commit: str, work: Path, out: Path) -> dict:
    if work.exists():
        raise SystemExit(f"{work} exists: a fresh clone needs a new folder")
    sha = subprocess.run(["git", "rev-parse", commit], cwd=REPO, check=True, capture_output=True, text=True)
    sha = sha.stdout.strip()
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out.with_suffix(".log"), "w") as log:
        t0 = time.perf_counter()
        _timed(["git", "clone", "-q", "--no-local", str(REPO), str(work)], REPO, log)
        _timed(["git", "checkout", "-q", sha], work, log)
        setup_s = _timed(["bash", "scripts/setup.sh"], work, log)
        main_s = _timed([".venv/bin/amplify-wm", "run", "--config", "configs/main.yaml"], work, log)
        total_s = round(time.perf_counter() - t0, 1)
    sys.path.insert(0, str(REPO / "benchmarks"))
    from bench_main_job import summarise

    result = {
        "commit": sha,
        "command": "git clone; bash scripts/setup.sh && .venv/bin/amplify-wm run --config configs/main.yaml",
        "cpus": os.cpu_count(),
        "wall_with_setup_s": total_s,
        "setup_s": setup_s,
        "main_job_s": main_s,
        "within_limit": total_s <= LIMIT_S,
        "limit_s": LIMIT_S,
        # ru_maxrss of the waited-for children: the largest process's peak (KiB on Linux).
        "peak_rss_mb_largest_process": round(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024),
        "stages": summarise(work / "runs" / "main"),
        **report_numbers(work / "runs" / "main"),
    }
    out.write_text(json.dumps(result, indent=2) + "\n")
    return result


def _min_s(seconds: float) -> str:
    whole = round(seconds)
    return f"{whole // 60} min {whole % 60} s"


def table(paths: list[Path]) -> str:
    runs = [json.loads(p.read_text()) for p in sorted(paths)]
    lines = [
        "| run | commit | with set-up | set-up | stages | peak RSS | forward / regression, moving ΔAUC | tokenizer "
        "| forward CPU s / step |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for i, r in enumerate(runs, 1):
        f = r["forward_moving"]
        lines.append(
            f"| {i} | {r['commit'][:7]} | {_min_s(r['wall_with_setup_s'])} "
            f"| {r['setup_s']:.0f} s | {r['stages']['stage_seconds_total']:.0f} s "
            f"| {r['peak_rss_mb_largest_process'] / 1024:.2f} GB "
            f"| {f['amplify']['delta_auc']:.3f} / {f['regression']['delta_auc']:.3f} "
            f"| {r['tokenizer_moving_delta_auc']:.3f} | {r['forward_train_cpu_s_per_step']:.3f} |"
        )
    fast = sum(r["within_limit"] for r in runs)
    ahead = sum(r["forward_minus_regression_delta_auc"] >= 0 for r in runs)
    lines.append("")
    lines.append(
        f"Within {LIMIT_S // 60} min with set-up: {fast} of {len(runs)}; forward ≥ regression: {ahead} of {len(runs)}."
    )
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--commit", default="HEAD")
    p.add_argument("--work", type=Path, help="the new folder to clone into (deleted afterwards unless --keep)")
    p.add_argument("--out", type=Path, help="the run's JSON (its log beside it, .log)")
    p.add_argument("--keep", action="store_true", help="keep the clone (its runs/ and .venv)")
    p.add_argument("--table", nargs="+", type=Path, help="print the table of these runs' JSONs")
    a = p.parse_args()
    if a.table:
        print(table(a.table))
        return
    if not (a.work and a.out):
        p.error("give --work NEW_FOLDER and --out RUN.json (or --table JSON...)")
    result = run_once(a.commit, a.work, a.out)
    if not a.keep:
        shutil.rmtree(a.work)
    print(json.dumps({k: v for k, v in result.items() if k != "stages"}, indent=2))


if __name__ == "__main__":
    main()
