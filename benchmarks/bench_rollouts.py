"""Rollout throughput: all episodes of a task batched over worker processes vs one environment at a time.

Same policy, same seeds, both in this run; prints JSON (simulator steps/s, the ratio, peak RSS of
this process and of its workers, and whether both ways gave the same episodes).

    OMP_NUM_THREADS=1 MUJOCO_GL=egl python benchmarks/bench_rollouts.py [--policy expert|BUNDLE]
        [--task button-press] [--episodes 8] [--max-env-steps 200] [--num-workers 2]
"""

from __future__ import annotations

import argparse
import json
import resource

from _common import timed  # beside this file


def peak_rss_mib() -> dict[str, float]:
    """Peak resident memory (MiB) of this process and of its largest child (the rollout workers)."""
    kib = 1024  # ru_maxrss is in KiB on Linux
    return {
        "peak_rss_main_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / kib,
        "peak_rss_largest_worker_mib": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / kib,
    }


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser()
    p.add_argument("--policy", default="expert")
    p.add_argument("--task", default="button-press")
    p.add_argument("--camera", default="corner")
    p.add_argument("--episodes", type=int, default=8)
    p.add_argument("--max-env-steps", type=int, default=200)
    p.add_argument("--num-workers", type=int, default=2)
    return p.parse_args()


def build(a: argparse.Namespace):
    """(policy, its identity, the task's episode specs), as ``eval policy`` makes them."""
    from policy.evaluate import EvalPolicyConfig, conditions, load_policy, task_specs
    from policy.rollouts import ExpertPolicy

    cfg = EvalPolicyConfig(
        policy=a.policy,
        tasks=[a.task],
        cameras=[a.camera],
        seeds=a.episodes,
        max_env_steps=a.max_env_steps,
        num_workers=a.num_workers,
        video=False,
        progress=False,
    )
    policy, ident = load_policy(cfg)
    size = tuple(getattr(policy, "image_size", None) or (128, 128))
    specs = task_specs(cfg, a.task, conditions(cfg, policy), size, isinstance(policy, ExpertPolicy))
    return policy, ident, specs


def main() -> None:
    from policy.rollouts import rollout

    # 1. The policy and the episodes.
    a = parse_args()
    policy, ident, specs = build(a)
    # 2. Batched over workers, then one environment at a time.
    tb, to = {}, {}
    batched, t_batched = timed(lambda: rollout(policy, specs, num_workers=a.num_workers, timing=tb))
    one, t_one = timed(lambda: [rollout(policy, [s], num_workers=0, timing=to)[0] for s in specs])
    steps = sum(r.env_steps for r in batched)
    same = all(
        (x.success, x.success_step, x.env_steps) == (y.success, y.success_step, y.env_steps)
        for x, y in zip(batched, one)
    )
    # 3. The JSON.
    result = {
        "policy": ident.get("kind", "expert"),
        "task": a.task,
        "camera": a.camera,
        "episodes": a.episodes,
        "max_env_steps": a.max_env_steps,
        "num_workers": a.num_workers,
        "simulator_steps": steps,
        "batched_seconds": t_batched,
        "one_at_a_time_seconds": t_one,
        "batched_env_steps_per_s": steps / t_batched,
        "one_at_a_time_env_steps_per_s": sum(r.env_steps for r in one) / t_one,
        "speedup": t_one / t_batched,
        "same_episodes": same,
        # Stepping only (environments made, episodes reset and run), without process start and env creation:
        "batched_loop_env_steps_per_s": steps / tb["loop_s"],
        "one_at_a_time_loop_env_steps_per_s": steps / to["loop_s"],
        "loop_speedup": to["loop_s"] / tb["loop_s"],
        "setup_seconds": {"batched": tb["setup_s"], "one_at_a_time": to["setup_s"]},
        "success_rate": sum(r.success for r in batched) / len(batched),
        **peak_rss_mib(),
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
