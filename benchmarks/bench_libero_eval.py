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
from pathlib import Path

from _common import throughput, timed  # beside this file
from bench_rollouts import peak_rss_mib


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser()
    p.add_argument("--policy", default="expert", help="expert (the scripted pick-and-place expert) or a bundle")
    p.add_argument("--suite", default="libero_object")
    p.add_argument("--tasks", nargs="+", type=int, default=[0, 1], help="task indices within the suite")
    p.add_argument("--episodes", type=int, default=2, help="init states per task, from init state 0")
    p.add_argument("--num-workers", type=int, default=2)
    return p.parse_args()


def run(a: argparse.Namespace, batched: bool, out: Path) -> tuple[dict, float]:
    """``evaluate_policy`` batched over workers or one environment at a time; its result and seconds."""
    from amplify_wm.config import load_config
    from policy.evaluate import EvalPolicyConfig, evaluate_policy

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
    return timed(lambda: evaluate_policy(cfg))


def episodes(out: Path) -> dict:
    """The episodes ``eval policy`` wrote to ``out``, per task file."""
    return {p.name: json.loads(p.read_text())["episodes"] for p in sorted((out / "tasks").glob("*.json"))}


def main() -> None:
    from policy.evaluate import DEFAULT_BATCH

    a = parse_args()
    # 1. Both layouts on the same episodes; the episodes they wrote compared.
    with tempfile.TemporaryDirectory() as tmp:
        single, t_single = run(a, False, Path(tmp) / "single")
        batched, t_batched = run(a, True, Path(tmp) / "batched")
        same = episodes(Path(tmp) / "single") == episodes(Path(tmp) / "batched")
    # 2. The JSON.
    n = single["episodes"]
    result = {
        "policy": a.policy,
        "suite": a.suite,
        "tasks": a.tasks,
        "init_states_per_task": a.episodes,
        "episodes": n,
        "num_workers": a.num_workers,
        "batch_size": DEFAULT_BATCH["libero"],
        **throughput(n, {"one_at_a_time": t_single, "batched": t_batched}, "episodes"),
        "same_episodes": same,
        "success_rate": {"one_at_a_time": single["mean_success"], "batched": batched["mean_success"]},
        **peak_rss_mib(),
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
