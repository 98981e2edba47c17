"""The tokenizer ablation at equal CPU time as one table and one plot.

    .venv/bin/python scripts/experiments/tokenizer_ablation_report.py runs/tokenizer/ablation \
        --plot docs/figures/tokenizer_ablation_cpu.png --json docs/benchmarks/tokenizer_ablation.json

Reads each run's ``train_log.jsonl`` (validation on every held-out window, with training CPU
time) and its ``eval_tokenizer_val.json`` (`amplify-wm eval tokenizer`: moving and all points,
codebook usage and perplexity). The switch of each run is read from its ``config.yaml`` against
the ``base`` run's, so the table cannot name a change the run did not have.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

# Fields that every run sets for itself (its length at equal CPU time and where it writes).
PER_RUN = {"out_dir", "train.steps", "train.warmup_steps", "train.eval_every", "train.save_every"}


def flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def read_runs(root: Path) -> tuple[list[dict], dict]:
    """One row per finished run (its switch against ``base``, its validation and evaluation), best
    moving-point ΔAUC first; and the zero-motion reference of the evaluation."""
    runs = sorted(r for r in root.iterdir() if (r / "eval_tokenizer_val.json").is_file())
    if not any(r.name == "base" for r in runs):
        raise SystemExit(f"{root}/base has not finished: it is the reference every switch is read against")
    base_cfg = flat(yaml.safe_load((root / "base" / "config.yaml").read_text()))
    rows, zero = [], None
    for run in runs:
        cfg = flat(yaml.safe_load((run / "config.yaml").read_text()))
        switch = {k: v for k, v in cfg.items() if k not in PER_RUN and base_cfg.get(k) != v}
        ev = json.loads((run / "eval_tokenizer_val.json").read_text())
        val = [json.loads(ln) for ln in (run / "train_log.jsonl").read_text().splitlines() if '"val"' in ln]
        mov = ev["moving_points"]
        zero = zero or {
            "moving_delta_auc": mov["zero_motion"]["delta_auc"],
            "moving_pixel_accuracy": mov["zero_motion"]["pixel_accuracy"],
            "delta_auc": ev["zero_motion"]["delta_auc"],
        }
        rows.append(
            {
                "run": run.name,
                "switch": switch,
                "steps": cfg["train.steps"],
                "cpu_min": val[-1]["cpu_s"] / 60,
                "moving_delta_auc": mov["reconstruction"]["delta_auc"],
                "moving_pixel_accuracy": mov["reconstruction"]["pixel_accuracy"],
                "moving_mse": mov["reconstruction"]["mse"],
                "delta_auc": ev["reconstruction"]["delta_auc"],
                "codes_used": ev["codebook"]["codes_used"],
                "perplexity": ev["codebook"]["perplexity"],
                "curve": [(r["cpu_s"], r["moving_delta_auc"]) for r in val],
            }
        )
    rows.sort(key=lambda r: -r["moving_delta_auc"])
    return rows, zero


def print_table(rows: list[dict], zero: dict) -> None:
    """The Markdown table, the zero-motion reference as its last row."""
    head = [
        "run",
        "switch",
        "steps",
        "train CPU min",
        "moving ΔAUC",
        "moving pixel acc.",
        "moving MSE",
        "all-point ΔAUC",
        "codes used",
        "perplexity",
    ]
    print("| " + " | ".join(head) + " |\n|" + "---|" * len(head))
    for r in rows:
        switch = ", ".join(f"{k.split('.', 1)[1]} {v}" for k, v in r["switch"].items()) or "–"
        print(
            f"| {r['run']} | {switch} | {r['steps']} | {r['cpu_min']:.1f} | {r['moving_delta_auc']:.3f} | "
            f"{r['moving_pixel_accuracy']:.3f} | {r['moving_mse']:.5f} | {r['delta_auc']:.4f} | "
            f"{r['codes_used']} | {r['perplexity']:.1f} |"
        )
    print(
        f"| zero motion | – | – | – | {zero['moving_delta_auc']:.3f} | {zero['moving_pixel_accuracy']:.3f} | – | "
        f"{zero['delta_auc']:.4f} | – | – |"
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("root")
    ap.add_argument("--plot", default=None)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    root = Path(args.root)
    rows, zero = read_runs(root)
    print_table(rows, zero)
    if args.plot:
        from amplify_wm.training.curves import compare_runs

        compare_runs(
            {r["run"]: root / r["run"] / "train_log.jsonl" for r in rows},
            args.plot,
            ["moving_delta_auc"],
            title="tokenizer ablation, held-out moving points",
            references={"moving_delta_auc": {"zero motion": zero["moving_delta_auc"]}},
        )
        print(f"\nwrote {args.plot}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"zero_motion": zero, "runs": rows}, indent=2, default=str))
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
