"""Per start (task, init state): the expert's success and step of success in each batch layout
(scripts/experiments/libero_batch_layout.sh), and the starts whose outcome differs between layouts.
    python scripts/experiments/libero_batch_layout_table.py runs/libero_batch_layout/batch* --out X.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def outcomes(run: Path) -> dict[str, tuple[bool, int | None]]:
    """``"task/init" -> (success, success_step)`` of one eval policy run."""
    out = {}
    for path in sorted((run / "tasks").glob("*.json")):
        task = json.loads(path.read_text())
        for ep in task["episodes"]:
            out[f"{task['task']}/init_{ep['seed']}"] = (bool(ep["success"]), ep["success_step"])
    return out


def table(runs: list[Path]) -> dict:
    per_run = {run.name: outcomes(run) for run in runs}
    starts = sorted(set.intersection(*(set(o) for o in per_run.values())))
    rows, differ = [], []
    for start in starts:
        seen = {name: per_run[name][start] for name in per_run}
        if len(set(seen.values())) > 1:
            differ.append(start)
        rows.append({"start": start} | {name: {"success": s, "success_step": t} for name, (s, t) in seen.items()})
    return {
        "command": "bash scripts/experiments/libero_batch_layout.sh",
        "layouts": list(per_run),
        "starts": len(starts),
        "success_rate": {name: sum(per_run[name][s][0] for s in starts) / len(starts) for name in per_run},
        "starts_whose_outcome_differs": differ,
        "rows": rows,
    }


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    result = table(args.runs)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps({k: result[k] for k in ("layouts", "starts", "success_rate", "starts_whose_outcome_differs")}))
