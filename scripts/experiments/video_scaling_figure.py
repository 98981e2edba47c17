"""Video scaling at CPU scale, both ends of the chain: the forward model's held-out plan quality and
the policy's closed-loop success, against the videos per task the forward model saw.

    .venv/bin/python scripts/experiments/video_scaling_figure.py \
        --results runs/experiments/video_scaling_cpu/results.json \
        --out docs/figures/policy_video_scaling_cpu.png --json docs/benchmarks/video_scaling_cpu.json

Reads what the experiment recorded, computes nothing new: per row of ``results.json`` its mean
success (± the table's standard error) and, for AMPLIFY rows, the forward model's last validation
point from its ``train_log.jsonl`` (next-token loss and token accuracy on the first 1280 held-out
windows, the trainer's validation) and the inverse model's held-out action MSE after each phase
(phase 1 on the tokenizer's codes of the true tracks, phase 2 on the forward model's plans).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def last_val(log: Path) -> dict | None:
    """The last validation record of a trainer's ``train_log.jsonl`` (None when it has none)."""
    if not log.is_file():
        return None
    rows = [json.loads(line) for line in log.read_text().splitlines() if line.strip()]
    vals = [r for r in rows if r.get("split") == "val"]
    return vals[-1] if vals else None


def row_summary(run: dict) -> dict:
    out = {
        "name": run["name"],
        "method": run["method"],
        "videos_per_task": run.get("x"),
        "success": run["mean_success"],
        "stderr": run["mean_stderr"],
        "episodes": run["episodes"],
    }
    if run.get("forward"):
        fwd = last_val(Path(run["forward"]).parent / "train_log.jsonl")
        if fwd is None:
            raise SystemExit(f"{run['name']}: no validation record beside {run['forward']}")
        out["forward_val"] = {
            "step": fwd["step"],
            "loss": fwd["loss"],
            "token_accuracy": fwd["token_accuracy"],
            "samples": fwd["samples"],
        }
    for phase in ("phase1", "phase2"):
        inv = last_val(Path(run["inverse"]) / phase / "train_log.jsonl")
        if inv is not None:
            out[f"inverse_{phase}_action_mse"] = inv["action_mse"]
    return out


def plot(rows: list[dict], expert: dict | None, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xs = [str(r["videos_per_task"]) for r in rows]
    fig, (left, right) = plt.subplots(1, 2, figsize=(9.0, 3.6))
    amp = [(i, r) for i, r in enumerate(rows) if "forward_val" in r]
    left.plot([i for i, _ in amp], [100 * r["forward_val"]["token_accuracy"] for _, r in amp], "o-", color="C0")
    left.set_ylabel("held-out token accuracy (%)", color="C0")
    twin = left.twinx()
    twin.plot([i for i, _ in amp], [r["forward_val"]["loss"] for _, r in amp], "s--", color="C3")
    twin.set_ylabel("held-out next-token loss", color="C3")
    left.set_xticks(range(len(xs)), xs)
    left.set_xlim(-0.5, len(xs) - 0.5)
    left.set_xlabel("videos per task (forward model)")
    left.set_title("forward model (1500 steps)")
    colours = ["C1" if "forward_val" not in r else "C0" for r in rows]
    right.bar(
        range(len(rows)),
        [100 * r["success"] for r in rows],
        0.7,
        yerr=[100 * r["stderr"] for r in rows],
        capsize=3,
        color=colours,
    )
    if expert:
        right.axhline(100 * expert["mean_success"], color="0.3", ls="--", lw=1, label="scripted expert")
        right.legend(fontsize=8, loc="lower right")
    right.set_xticks(range(len(xs)), [f"{x}\n{'BC' if c == 'C1' else 'AMPLIFY'}" for x, c in zip(xs, colours)])
    right.set_ylim(0, 105)
    right.set_ylabel("mean success (%)")
    right.set_title("policy, inverse model on 2 demos per task")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--results", default="runs/experiments/video_scaling_cpu/results.json")
    parser.add_argument("--out", default="docs/figures/policy_video_scaling_cpu.png")
    parser.add_argument("--json", default=None, help="also write the summary here")
    args = parser.parse_args(argv)
    results = json.loads(Path(args.results).read_text())
    rows = [row_summary(r) for r in results["runs"]]
    expert = results.get("expert")
    summary = {
        "results": args.results,
        "rows": rows,
        "expert": {"success": expert["mean_success"], "stderr": expert["mean_stderr"]} if expert else None,
    }
    plot(rows, expert, Path(args.out))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary))
    return summary


if __name__ == "__main__":
    main()
