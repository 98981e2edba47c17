"""The first-frame switch against AVDC's target: held-out PSNR and SSIM against training CPU minutes.

    python scripts/experiments/video_first_frame.py --out runs/video/first_frame          # the main job's data
    python scripts/experiments/video_first_frame.py --summary runs/video/first_frame      # table + plot only

For each ``model.target`` (``frames``: AVDC's; ``residual``: the first-frame switch) one video model
is trained with the same preset, data, steps and seed, keeping a checkpoint every ``--every``
steps; the targets train side by side, one thread each, so their CPU minutes are alike. Every
checkpoint is then scored by ``amplify-wm eval video`` on the same held-out clips, seeds and
sampler (DDPM-100 by default): copying the first frame, text + predicted tokens and text + true
tokens (``--text_only``: text-only models, scored alone). The curve (step, training CPU minutes
from the checkpoint's ``trainer_state.json``, PSNR and SSIM of every row) is written to
``<out>/curve.json`` and ``<out>/curve.png``. Everything is skipped when its output exists, so a
stopped run continues where it stopped.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CLI = [sys.executable, "-m", "amplify_wm.cli"]
ROWS = ("copy_first_frame", "text_only", "predicted_tokens", "true_tokens")


def run(cmd: list[str], log: Path) -> None:
    """One CLI call, its output in ``log``; a failure stops the script with the log's tail."""
    env = {**os.environ, "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "1")}
    with open(log, "w") as f:
        code = subprocess.call(cmd, stdout=f, stderr=subprocess.STDOUT, cwd=ROOT, env=env)
    if code:
        raise SystemExit(f"failed ({code}): {' '.join(cmd)}\n{log.read_text()[-2000:]}")


def checkpoints(run_dir: Path) -> list[Path]:
    return sorted((run_dir / "checkpoints").glob("step_*"), key=lambda p: int(p.name.split("_")[1]))


def train_command(args, target: str, run_dir: Path) -> list[str]:
    """``train video`` of one target, keeping every ``--every``-th checkpoint; resumes where it stopped."""
    model = (
        ["--model.use_motion", "false", "--tokenizer", "null"] if args.text_only else ["--tokenizer", args.tokenizer]
    )
    return CLI + [
        "train",
        "video",
        "--config",
        args.config,
        "--data.data",
        args.data,
        "--data.tracks",
        args.tracks,
        "--data.views",
        f"[{args.view}]",
        *model,
        "--model.target",
        target,
        "--train.steps",
        str(args.steps),
        "--train.save_every",
        str(args.every),
        "--train.eval_every",
        str(args.every),
        "--train.keep_checkpoints",
        "1000",
        "--train.seed",
        str(args.seed),
        "--train.resume",
        "true",
        "--train.progress",
        "false",
        "--cache_dir",
        args.cache_dir,
        "--out_dir",
        str(run_dir),
    ]


def eval_command(args, ckpt: Path, out: Path, gif: bool) -> list[str]:
    """``eval video`` of one checkpoint on the held-out clips, written to ``out``."""
    base = ["--baseline", "null"] if args.text_only else ["--baseline", "null", "--forward", args.forward]
    return CLI + [
        "eval",
        "video",
        "--checkpoint",
        str(ckpt / "model"),
        *base,
        "--clip_starts",
        args.clip_starts,
        "--sampler",
        args.sampler,
        "--steps",
        str(args.sample_steps),
        "--gif",
        str(gif).lower(),
        "--cache_dir",
        args.cache_dir,
        "--device",
        "cpu",
        "--out",
        str(out),
    ]


def one_target(args, target: str) -> None:
    """Train one target (resumable), then score each of its checkpoints."""
    run_dir = Path(args.out) / (f"{target}_text" if args.text_only else target)
    run_dir.mkdir(parents=True, exist_ok=True)
    if not (run_dir / "model" / "model.safetensors").is_file():
        run(train_command(args, target, run_dir), run_dir.parent / f"{run_dir.name}_train.log")
    for ckpt in checkpoints(run_dir):
        out = run_dir / "eval" / f"{ckpt.name}_{args.sampler}{args.sample_steps}.json"
        if out.is_file():
            continue
        out.parent.mkdir(exist_ok=True)
        run(eval_command(args, ckpt, out, gif=ckpt == checkpoints(run_dir)[-1]), out.with_suffix(".log"))


def summary(out_dir: Path, tag: str) -> dict:
    """Every scored checkpoint of every run under ``out_dir``: the curve table, written with its plot."""
    rows = []
    for run_dir in sorted(p for p in out_dir.iterdir() if (p / "checkpoints").is_dir()):
        for ckpt in checkpoints(run_dir):
            scored = run_dir / "eval" / f"{ckpt.name}_{tag}.json"
            if not scored.is_file():
                continue
            result, state = json.loads(scored.read_text()), json.loads((ckpt / "trainer_state.json").read_text())
            row = {
                "run": run_dir.name,
                "step": state["step"],
                "cpu_min": round(state["cpu_s"] / 60, 2),
                "wall_min": round(state["time_s"] / 60, 2),
                "clips": result["clips"],
                "sampler": f"{result['sampler']}-{result['steps']}",
            }
            for name in ROWS:
                if name in result:
                    row[name] = {k: result[name][k] for k in ("psnr", "psnr_sem", "ssim", "ssim_sem")}
                    if name != "copy_first_frame":
                        row[name]["minus_copy"] = {
                            k: result[f"{name}_minus_copy_first_frame"][k]
                            for k in ("psnr", "psnr_sem", "ssim", "ssim_sem")
                        }
                    if "adherence" in result and name in result["adherence"]:
                        row[name]["adherence_delta_auc"] = result["adherence"][name]["vs_true"]["delta_auc"]
            rows.append(row)
    table = {"about": __doc__.split("\n")[0], "sampler": tag, "rows": rows}
    tmp = out_dir / "curve.json.partial"
    tmp.write_text(json.dumps(table, indent=2))
    tmp.replace(out_dir / "curve.json")
    plot(table, out_dir / "curve.png")
    return table


def plot(table: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    runs = sorted({r["run"] for r in table["rows"]})
    for ax, metric in zip(axes, ("psnr", "ssim")):
        copy = [r["copy_first_frame"][metric] for r in table["rows"] if "copy_first_frame" in r]
        if copy:
            ax.axhline(copy[0], color="grey", ls="--", label="copy the first frame")
        for run_name in runs:
            rows = [r for r in table["rows"] if r["run"] == run_name]
            for name, style in (("true_tokens", "-"), ("predicted_tokens", ":"), ("text_only", "-")):
                pts = [(r["cpu_min"], r[name][metric]) for r in rows if name in r]
                if pts:
                    ax.plot(*zip(*pts), style, marker="o", label=f"{run_name}: {name.replace('_', ' ')}")
        ax.set_xlabel("training CPU minutes")
        ax.set_ylabel(metric.upper())
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"held-out clips, {table['sampler']}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default="runs/video/first_frame")
    parser.add_argument("--summary", default=None, help="only rebuild the table and plot of this folder")
    parser.add_argument("--config", default="configs/video/tiny.yaml")
    parser.add_argument("--data", default="runs/main/data/metaworld")
    parser.add_argument("--tracks", default="runs/main/tracks/sim")
    parser.add_argument("--view", default="corner")
    parser.add_argument("--tokenizer", default="runs/main/tokenizer")
    parser.add_argument("--forward", default="runs/main/forward")
    parser.add_argument("--targets", nargs="+", default=["frames", "residual"])
    parser.add_argument("--text_only", action="store_true", help="text-only models instead of motion ones")
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--every", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--clip_starts", default="[0,8]")
    parser.add_argument("--sampler", default="ddpm")
    parser.add_argument("--sample_steps", type=int, default=100)
    parser.add_argument("--cache_dir", default="runs/cache")
    args = parser.parse_args(argv)
    tag = f"{args.sampler}{args.sample_steps}"
    if args.summary:
        print(json.dumps(summary(Path(args.summary), tag), indent=1))
        return
    errors = []

    def worker(target):
        try:
            one_target(args, target)
        except SystemExit as err:  # reported after both finish
            errors.append(str(err))

    threads = [threading.Thread(target=worker, args=(t,)) for t in args.targets]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    if errors:
        raise SystemExit("\n".join(errors))
    print(json.dumps(summary(Path(args.out), tag), indent=1))


if __name__ == "__main__":
    main()
