"""Evaluation throughput: rollouts per minute of ``eval policy``, today's layout against the
earlier one, in the same run on the same episodes; prints JSON.

- baseline: one task per batch (``pack_tasks false``, so worker processes and environments are
  made per task) and every episode rendered: the evaluator without ``pack_tasks``;
- packed (the default): whole tasks packed into batches of up to ``batch_size`` episodes, one
  batched policy call per control step across tasks, and the scripted expert renders only the
  episodes its video draws.

Both write their results to temporary folders (nothing is reused between them) and must give the
same episodes (success, success step, length).

``--before CHECKOUT`` also times ``amplify-wm eval policy`` run from another checkout of this
repository (e.g. ``git worktree add /tmp/before <commit>``, with this venv) on the same episodes: the
code as it was, environment construction included (it made each environment through MT1's
50-goal benchmark).

    OMP_NUM_THREADS=1 MUJOCO_GL=egl python benchmarks/bench_eval.py [--policy expert|BUNDLE]
        [--tasks door-open door-close ...] [--cameras corner corner2 corner3] [--seeds 3] [--num-workers 2]
        [--before /tmp/before]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))  # the other benchmarks, beside this file

from _common import add_metaworld_eval_arguments, random_bundle, run_eval_policy, task_episodes, throughput, timed
from bench_rollouts import peak_rss_mib  # noqa: E402

import policy.evaluate as ev  # noqa: E402


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser()
    p.add_argument(
        "--policy",
        default="expert",
        help="expert, a bundle, random: the experiments presets' AMPLIFY with seeded random weights "
        "(benchmarks/bench_policy.py), which fails every episode, so each runs its 500 steps; or "
        "trained-world: the trained experiments tokenizer and forward model with a random inverse "
        "model (realistic plans; random weights plan the same codes at every step)",
    )
    add_metaworld_eval_arguments(p, seeds=1)
    p.add_argument("--video-episodes", type=int, default=4)
    p.add_argument("--before", default=None, help="another checkout whose `eval policy` is timed too")
    return p.parse_args()


def resolve_policy(a: argparse.Namespace, keep: Path) -> str:
    """The label of ``--policy`` in the JSON; ``random`` and ``trained-world`` are built as a bundle
    under ``keep`` and ``a.policy`` set to it."""
    if a.policy not in ("random", "trained-world"):
        return a.policy
    world = (Path("runs/tokenizer/experiments/model"), Path("runs/forward/experiments/model"))
    label = {
        "random": "random AMPLIFY (experiments presets)",
        "trained-world": "trained tokenizer and forward model (runs/*/experiments), random inverse model",
    }[a.policy]
    a.policy = random_bundle(keep, world=world if a.policy == "trained-world" else None)
    return label


def run_here(a: argparse.Namespace, packed: bool, out: Path) -> tuple[dict, float]:
    """``evaluate_policy`` in this process, packed or in the earlier layout; its result and seconds."""
    cfg = ev.EvalPolicyConfig(
        policy=a.policy,
        tasks=a.tasks,
        cameras=a.cameras,
        seeds=a.seeds,
        num_workers=a.num_workers,
        video=True,
        video_episodes=a.video_episodes,
        pack_tasks=packed,
        out_dir=str(out),
        progress=False,
    )
    real = ev.task_specs
    if not packed:  # the earlier layout rendered every episode, the expert's too
        ev.task_specs = lambda *args, **kw: [dataclasses.replace(s, render=True) for s in real(*args, **kw)]
    try:
        return timed(lambda: ev.evaluate_policy(cfg))
    finally:
        ev.task_specs = real


def run_before(a: argparse.Namespace, out: Path) -> float:
    """``amplify-wm eval policy`` run from the ``--before`` checkout; its seconds."""
    return run_eval_policy(a.before, ["-m", "amplify_wm.cli"], a, a.policy, out, video_episodes=a.video_episodes)


def main() -> None:
    # 1. Arguments and the policy.
    a = parse_args()
    keep = tempfile.TemporaryDirectory()
    label = resolve_policy(a, Path(keep.name))
    # 2. The arms, on the same episodes; the episodes they wrote compared.
    extra = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        if a.before:
            t_before = run_before(a, tmp / "before")
        base, t_base = run_here(a, False, tmp / "baseline")
        packed, t_packed = run_here(a, True, tmp / "packed")
        same = task_episodes(tmp / "baseline", a.tasks) == task_episodes(tmp / "packed", a.tasks)
        n = base["episodes"]
        if a.before:
            extra = {
                "before_checkout": a.before,
                "before_seconds": t_before,
                "before_rollouts_per_min": 60 * n / t_before,
                "speedup_vs_before": t_before / t_packed,
                "same_episodes_as_before": task_episodes(tmp / "before", a.tasks)
                == task_episodes(tmp / "packed", a.tasks),
            }
    # 3. The JSON.
    result = {
        **extra,
        "policy": label,
        "tasks": len(a.tasks),
        "cameras": a.cameras,
        "seeds": a.seeds,
        "rollouts": n,
        "num_workers": a.num_workers,
        "batch_size": ev.DEFAULT_BATCH["metaworld"],
        **throughput(n, {"baseline": t_base, "packed": t_packed}, "rollouts"),
        "same_episodes": same,
        "success_rate": {"baseline": base["mean_success"], "packed": packed["mean_success"]},
        **peak_rss_mib(),
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
