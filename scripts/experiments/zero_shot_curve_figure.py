"""One zero-shot curve (figure and table) from the runs of one preset evaluated in several sessions.

A session's machine can be replaced before every point of configs/experiments/zero_shot_many_cpu.yaml
has run; each session then records the points it ran (its ``results.json``, copied under
docs/benchmarks/). This script joins such files into one table and curve, checked to be the same
experiment: the same tasks, split and evaluation (seeds, cameras, steps), so every row stands on the
same held-out episodes. A run named in several files is taken from the last one given.

  .venv/bin/python scripts/experiments/zero_shot_curve_figure.py docs/figures/zero_shot_many_cpu.png \
      docs/benchmarks/zero_shot_many_cpu_points_5_10.json docs/benchmarks/zero_shot_many_cpu_points_20_39.json
"""

import argparse
import json
from pathlib import Path

from amplify_wm.config import atomic_write_text
from policy.experiments import plot_results, results_table

SAME = ("name", "tasks", "split", "eval")  # what every file must share to be one experiment


def join(files: list[Path]) -> dict:
    parts = [json.loads(f.read_text()) for f in files]
    for f, p in zip(files[1:], parts[1:]):
        for key in SAME:
            if p.get(key) != parts[0].get(key):
                raise SystemExit(f"{f}: its {key!r} differs from {files[0]}'s: not the same experiment")
    runs: dict[str, dict] = {}
    expert = None
    for p in parts:
        runs.update({r["name"]: r for r in p["runs"]})
        expert = p.get("expert") or expert
    order = {"AMPLIFY": 0, "BC": 1}
    rows = sorted(runs.values(), key=lambda r: (order.get(r["method"], 2), float(r["x"])))
    return {
        **parts[0],
        "runs": rows,
        "expert": expert,
        "description": parts[0]["description"] + f" Joined from {', '.join(f.name for f in files)}.",
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out", type=Path, help="the figure (.png); the table is written beside it (.md)")
    parser.add_argument("results", type=Path, nargs="+", help="results.json files of the same experiment")
    args = parser.parse_args()
    results = join(args.results)
    plot_results(results, args.out)
    atomic_write_text(args.out.with_suffix(".md"), results_table(results))
    print(f"{args.out} and {args.out.with_suffix('.md')}: {len(results['runs'])} runs")


if __name__ == "__main__":
    main()
