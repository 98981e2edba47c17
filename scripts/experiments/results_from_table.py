"""Rows of a results table in docs/RESULTS.md back into an experiment's ``results.json`` form.

A session whose machine was replaced keeps its numbers only in docs/RESULTS.md, not its
``results.json``. This script reads the first table under one heading of RESULTS (the layout
``policy.experiments.results_table`` writes: run, method, condition, one column per task, mean ±
s.e., episodes). Every row becomes a run, and the scripted expert's row becomes the expert. The
fields that say which experiment it was (name, tasks, split, evaluation) come from a
``results.json`` of the same preset; its runs are not copied.

- Per task, the table's percentage is read as successes of ``episodes / tasks`` rollouts and
  scored by the evaluator's own ``success_stats`` (rate and binomial standard error).
- The mean and its error are the table's own. The script stops if they do not agree, within
  rounding, with the per-task cells.

The output says in its description that it was transcribed, and from where.

  .venv/bin/python scripts/experiments/results_from_table.py docs/RESULTS.md \
      "### The zero-shot curve (item 2): the first points" runs/experiments/zero_shot_many_cpu/results.json \
      docs/benchmarks/zero_shot_many_cpu_points_5_10.json
"""

import argparse
import json
import math
from pathlib import Path

from amplify_wm.config import atomic_write_text
from policy.evaluate import success_stats
from policy.experiments import short_task_names


def table_under(markdown: str, heading: str) -> list[list[str]]:
    lines = markdown.splitlines()
    if heading not in lines:
        raise SystemExit(f"no heading {heading!r}")
    rows = []
    for line in lines[lines.index(heading) + 1 :]:
        if line.startswith("#"):
            break
        if line.startswith("|"):
            rows.append([c.strip() for c in line.strip().strip("|").split("|")])
        elif rows:
            break
    if len(rows) < 3:
        raise SystemExit(f"no table under {heading!r}")
    return [rows[0], *rows[2:]]  # the header and the rows, without the |---| line


def transcribe(markdown: str, heading: str, template: dict, source: str) -> dict:
    head, *rows = table_under(markdown, heading)
    tasks = template["tasks"]
    short = short_task_names(tasks)
    missing = [s for s in short if s not in head]
    if missing:
        raise SystemExit(f"the table has no column for {missing}")
    col = {t: head.index(s) for t, s in zip(tasks, short)}
    i_mean, i_eps = head.index("mean ± s.e."), head.index("episodes")
    train = (template.get("split") or {}).get("train_tasks") or []
    runs, expert = [], None
    for cells in rows:
        episodes = int(cells[i_eps])
        per_task = episodes // len(tasks)
        # Per task: the successes the percentage stands for, scored as the evaluator scores them.
        wins = {t: round(float(cells[col[t]]) / 100 * per_task) for t in tasks}
        per = {t: success_stats([True] * k + [False] * (per_task - k)) for t, k in wins.items()}
        mean, stderr = (float(v) / 100 for v in cells[i_mean].split("±"))
        own_mean = sum(r["success_rate"] for r in per.values()) / len(tasks)
        own_err = math.sqrt(sum(r["stderr"] ** 2 for r in per.values())) / len(tasks)
        if abs(own_mean - mean) > 0.0006 or abs(own_err - stderr) > 0.0006:
            raise SystemExit(
                f"{cells[0]}: the mean {cells[i_mean]} disagrees with its cells "
                f"({100 * own_mean:.1f} ± {100 * own_err:.1f})"
            )
        row = {
            "name": cells[0],
            "method": cells[1],
            "x": cells[2],
            "tasks": per,
            "mean_success": mean,
            "mean_stderr": stderr,
            "episodes": episodes,
            "transcribed_from": source,
        }
        if cells[1] == "scripted expert":
            expert = {**row, "kind": "expert"}
            continue
        if cells[2].isdigit():
            row["train_tasks"] = train[: int(cells[2])]
        runs.append(row)
    keep = {k: template[k] for k in ("version", "name", "x_label", "tasks", "split", "eval") if k in template}
    return {
        **keep,
        "description": f"{template['description']} Transcribed from {source}, not a run's own file.",
        "runs": runs,
        "expert": expert,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("markdown", type=Path)
    parser.add_argument("heading", help="the heading line exactly, with its #s")
    parser.add_argument("template", type=Path, help="a results.json of the same preset (name, tasks, split, eval)")
    parser.add_argument("out", type=Path)
    args = parser.parse_args()
    source = f"{args.markdown}, '{args.heading.lstrip('# ')}'"
    results = transcribe(args.markdown.read_text(), args.heading, json.loads(args.template.read_text()), source)
    atomic_write_text(args.out, json.dumps(results, indent=2) + "\n")
    print(f"{args.out}: {len(results['runs'])} runs, expert {'yes' if results['expert'] else 'no'}")


if __name__ == "__main__":
    main()
