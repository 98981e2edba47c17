"""The last validation record of several runs as a Markdown table (and the points at equal time).

    .venv/bin/python scripts/experiments/val_table.py runs/tokenizer/study/* --metrics loss moving_delta_auc
    .venv/bin/python scripts/experiments/val_table.py runs/forward/encoders/* --metrics loss token_accuracy \
        --plot docs/figures/forward_encoders_cpu_time.png

Reads each run's ``train_log.jsonl`` (written by the trainer); with ``--plot``, draws the
validation metrics against training CPU time (``amplify_wm.training.curves.compare_runs``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--metrics", nargs="+", required=True)
    ap.add_argument("--plot", default=None)
    args = ap.parse_args()
    runs = [Path(r) for r in args.runs if (Path(r) / "train_log.jsonl").is_file()]
    head = ["run", "steps", "train CPU min", "train wall min", *args.metrics]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for run in runs:
        val = [json.loads(ln) for ln in (run / "train_log.jsonl").read_text().splitlines() if '"val"' in ln]
        if not val:
            continue
        last = val[-1]
        cells = [
            run.name,
            str(last["step"]),
            f"{last.get('cpu_s', float('nan')) / 60:.1f}",
            f"{last.get('time_s', float('nan')) / 60:.1f}",
        ]
        cells += [f"{last[m]:.4g}" if m in last else "-" for m in args.metrics]
        print("| " + " | ".join(cells) + " |")
    if args.plot:
        from amplify_wm.training.curves import compare_runs

        compare_runs({r.name: r / "train_log.jsonl" for r in runs}, args.plot, args.metrics)
        print(f"\nwrote {args.plot}")


if __name__ == "__main__":
    main()
