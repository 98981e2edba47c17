"""Two policies' closed-loop episodes paired by start: which starts only one of them solves.

    .venv/bin/python scripts/experiments/paired_rollouts.py \
        runs/experiments/libero_object_in_distribution_10_cpu/eval/amplify \
        runs/experiments/libero_object_in_distribution_10_cpu/eval/bc

Every row of an experiment is evaluated from the same starts (LIBERO's init states, Meta-World's
seeds and cameras), so its episodes pair one to one. This reads each evaluation's per-task results
(``<eval dir>/tasks/*.json``, as ``eval policy`` writes them), pairs the episodes by (task, camera,
seed), and prints JSON: per task and in all, how many starts both, only the first, only the second
and neither solved, and the exact two-sided sign test on the discordant starts (McNemar's exact
test: under "no difference" each discordant start is a fair coin). The starts are the evaluation's
random draw; one training run per policy, so the spread over training seeds is not in it.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path


def read_episodes(eval_dir: Path) -> dict[tuple[str, str, int], bool]:
    """(task, camera, seed) -> success, from every task file of one evaluation."""
    files = sorted((eval_dir / "tasks").glob("*.json"))
    if not files:
        raise SystemExit(f"{eval_dir}: no tasks/*.json (not an `eval policy` output folder, or nothing landed yet)")
    out = {}
    for f in files:
        result = json.loads(f.read_text())
        for e in result["episodes"]:
            out[(result["task"], e["camera"], int(e["seed"]))] = bool(e["success"])
    return out


def sign_test(k: int, n: int) -> float:
    """Exact two-sided binomial p-value of ``k`` of ``n`` discordant pairs going one way, p = 1/2."""
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, i) for i in range(min(k, n - k) + 1)) / 2**n
    return min(1.0, 2 * tail)


def counts(pairs: list[tuple[bool, bool]]) -> dict:
    both = sum(a and b for a, b in pairs)
    only_a = sum(a and not b for a, b in pairs)
    only_b = sum(b and not a for a, b in pairs)
    return {
        "starts": len(pairs),
        "both": both,
        "only_first": only_a,
        "only_second": only_b,
        "neither": len(pairs) - both - only_a - only_b,
        "first": both + only_a,
        "second": both + only_b,
        "sign_test_p": sign_test(only_a, only_a + only_b),
    }


def compare(first: dict, second: dict) -> dict:
    """The paired counts per task and in all; the two evaluations must hold the same starts."""
    if set(first) != set(second):
        missing = sorted(set(first) ^ set(second))[:3]
        raise SystemExit(
            f"the two evaluations are not from the same starts (e.g. {missing}); "
            "pair only rows of one experiment, after both have finished the same tasks"
        )
    by_task: dict[str, list[tuple[bool, bool]]] = {}
    for k in sorted(first):
        by_task.setdefault(k[0], []).append((first[k], second[k]))
    return {
        "tasks": {t: counts(p) for t, p in by_task.items()},
        "all": counts([p for ps in by_task.values() for p in ps]),
    }


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("first", type=Path, help="an `eval policy` output folder (holding tasks/)")
    ap.add_argument("second", type=Path, help="another, of the same experiment")
    ap.add_argument("--common", action="store_true", help="pair only the tasks both have finished")
    args = ap.parse_args(argv)
    first, second = read_episodes(args.first), read_episodes(args.second)
    if args.common:
        done = {t for t, _, _ in first} & {t for t, _, _ in second}
        first = {k: v for k, v in first.items() if k[0] in done}
        second = {k: v for k, v in second.items() if k[0] in done}
    print(json.dumps({"first": str(args.first), "second": str(args.second), **compare(first, second)}, indent=2))


if __name__ == "__main__":
    sys.exit(main())
