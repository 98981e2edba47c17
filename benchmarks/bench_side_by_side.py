"""Two small trainings on a 2-core machine: one after the other on every thread, or side by side in
their own processes on one thread each (``amplify_wm.training.runs.train_side_by_side``, which the
main job uses for the forward model and the regressor, and for its two video models). Trains the
finished main job's own forward model and regressor (their saved configs) for ``--steps`` steps
each, both ways, in the same run, and prints JSON: the wall time of each way and their ratio.
``--num_workers`` sets both trainings' loader workers (default: their saved configs').

    .venv/bin/python benchmarks/bench_side_by_side.py --from runs/main --steps 100 --num_workers 0 \\
        --out docs/benchmarks/bench_side_by_side.json
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import tempfile
import time
from pathlib import Path

import torch

from amplify_wm.commands.forward import TrainForwardConfig, TrainRegressorConfig, train_forward, train_regressor
from amplify_wm.config import load_config
from amplify_wm.training.runs import train_side_by_side


def _jobs(run: Path, steps: int, out: Path, num_workers: int | None = None) -> list:
    jobs = []
    for kind, cls, fn in (
        ("forward", TrainForwardConfig, train_forward),
        ("regressor", TrainRegressorConfig, train_regressor),
    ):
        over = {
            "out_dir": str(out / kind),
            "train.steps": steps,
            "train.eval_every": 0,
            "train.save_every": steps,
            "train.progress": False,
            **({} if num_workers is None else {"train.num_workers": num_workers}),
        }
        jobs.append((kind, load_config(cls, run / kind / "config.yaml", over), f"bench-{kind}-{steps}", fn))
    return jobs


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--from", dest="source", type=Path, default=Path("runs/main"), help="a finished main job")
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--num_workers", type=int, help="both trainings' loader workers (default: as saved)")
    p.add_argument("--out", type=Path)
    a = p.parse_args()
    threads = os.cpu_count()
    workers = "" if a.num_workers is None else f" --num_workers {a.num_workers}"
    result = {"command": f"python benchmarks/bench_side_by_side.py --from {a.source} --steps {a.steps}{workers}"}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        torch.set_num_threads(threads)
        # Warm-up (untimed): the page cache and the cached text embeddings, which the first way
        # would otherwise pay for alone.
        train_side_by_side(_jobs(a.source, 2, tmp / "warm_up"), parallel=False)
        t0 = time.perf_counter()
        train_side_by_side(_jobs(a.source, a.steps, tmp / "in_turn", a.num_workers), parallel=False)
        result["in_turn_s"] = round(time.perf_counter() - t0, 1)
        t0 = time.perf_counter()
        train_side_by_side(_jobs(a.source, a.steps, tmp / "side_by_side", a.num_workers), parallel=True)
        result["side_by_side_s"] = round(time.perf_counter() - t0, 1)
    result.update(
        {
            "steps_each": a.steps,
            "num_workers": "as saved" if a.num_workers is None else a.num_workers,
            "cpus": threads,
            "in_turn_threads": threads,
            "side_by_side_threads_each": 1,
            "speedup_side_by_side": round(result["in_turn_s"] / result["side_by_side_s"], 3),
            "peak_rss_mb": {
                "self": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024),
                "largest_child": round(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024),
            },
        }
    )
    text = json.dumps(result, indent=2)
    if a.out:
        a.out.write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
