"""LIBERO evaluation throughput: episodes per minute of ``eval policy`` in LIBERO, batched over
worker processes (the default layout) against one environment at a time, on the same episodes;
prints JSON.

- one at a time: ``batch_size 1``, no worker processes (``num_workers 0``), one task per batch:
  each episode makes its environment, rolls out and closes it before the next starts;
- batched: whole tasks packed into batches of up to ``batch_size`` episodes (LIBERO's default, 8),
  stepped together over ``--num-workers`` worker processes, one batched policy call per step.

Both write to temporary folders (nothing is reused between them) and must give the same episodes
(success, success step, length). Needs the ``libero`` extra and ``MUJOCO_GL=egl``.

    OMP_NUM_THREADS=1 MUJOCO_GL=egl python benchmarks/bench_libero_eval.py [--policy expert|BUNDLE]
        [--suite libero_object] [--tasks 0 1] [--episodes 2] [--num-workers 2]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--policy", default="expert", help="expert (the scripted pick-and-place expert) or a bundle")
    p.add_argument("--suite", default="libero_object")
    p.add_argument("--tasks", nargs="+", type=int, default=[0, 1], help="task indices within the suite")
    p.add_argument("--episodes", type=int, default=2, help="init states per task, from init state 0")
    p.add_argument("--num-workers", type=int, default=2)
    a = p.parse_args()

    from bench_rollouts import peak_rss_mib  # beside this file

    from amplify_wm.config import load_config
    from policy.evaluate import DEFAULT_BATCH, EvalPolicyConfig, evaluate_policy

    def run(batched: bool, out: Path) -> tuple[dict, float]:
        layout = (
            {"num_workers": a.num_workers, "pack_tasks": True}
            if batched
            else {"num_workers": 0, "batch_size": 1, "pack_tasks": False}
        )
        cfg = load_config(
            EvalPolicyConfig,
            "configs/eval/libero.yaml",
            {
                "policy": a.policy,
                "libero": {"suite": a.suite, "tasks": a.tasks, "episodes": a.episodes},
                "video": False,
                "progress": False,
                "out_dir": str(out),
                **layout,
            },
        )
        t0 = time.perf_counter()
        result = evaluate_policy(cfg)
        return result, time.perf_counter() - t0

    with tempfile.TemporaryDirectory() as tmp:
        single, t_single = run(False, Path(tmp) / "single")
        batched, t_batched = run(True, Path(tmp) / "batched")

        def episodes(root: str) -> dict:
            return {
                p.name: json.loads(p.read_text())["episodes"]
                for p in sorted((Path(tmp) / root / "tasks").glob("*.json"))
            }

        same = episodes("single") == episodes("batched")
    n = single["episodes"]
    print(
        json.dumps(
            {
                "policy": a.policy,
                "suite": a.suite,
                "tasks": a.tasks,
                "init_states_per_task": a.episodes,
                "episodes": n,
                "num_workers": a.num_workers,
                "batch_size": DEFAULT_BATCH["libero"],
                "one_at_a_time_seconds": t_single,
                "batched_seconds": t_batched,
                "one_at_a_time_episodes_per_min": 60 * n / t_single,
                "batched_episodes_per_min": 60 * n / t_batched,
                "speedup": t_single / t_batched,
                "same_episodes": same,
                "success_rate": {"one_at_a_time": single["mean_success"], "batched": batched["mean_success"]},
                **peak_rss_mib(),
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
