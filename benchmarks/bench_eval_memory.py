"""Evaluation memory: peak resident memory of ``eval policy`` at the default Meta-World batch, this
checkout against another (``--before``), in the same run on the same episodes; prints JSON.

A policy that reads images renders every episode, so every environment of a batch holds a
renderer. Before render contexts were shared, each held its own (about 110 MB with MuJoCo's 4096 px
shadow map) beside its model and data (about 35 MB); now the environments of one task in a worker
share one (``amplify_wm.sim.render.shared_context_renderer``) and the unused shadow map is gone.

Each arm is its own ``amplify-wm eval policy`` process, wrapped so that it reports its own peak RSS
and its largest rollout worker's (``resource.getrusage``); both must give the same episodes. The
default is the AVDC evaluation's 11 tasks x 3 cameras x 3 seeds = 99 episodes at the default
``batch_size`` with a policy that reads images: the experiments presets' AMPLIFY with seeded random
weights (``benchmarks/bench_policy.py``). ``--max-env-steps`` shortens the episodes: memory is
reached when the environments are made and first rendered, so the default 40 (10 control steps)
measures the peak of a whole evaluation in a minute or two.

    git worktree add /tmp/before <commit>   # the code to compare against, run with this venv
    OMP_NUM_THREADS=1 MUJOCO_GL=egl python benchmarks/bench_eval_memory.py --before /tmp/before
        [--tasks ...] [--cameras corner corner2 corner3] [--seeds 3] [--max-env-steps 40] [--policy BUNDLE]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))  # the other benchmarks, beside this file

from _common import add_metaworld_eval_arguments, random_bundle, run_eval_policy, task_episodes

import policy.evaluate as ev  # noqa: E402

# Runs the CLI in this process and writes its peak RSS and its largest child's (the rollout workers).
_WRAPPER = """
import json, resource, sys
from amplify_wm.cli import main
code = main(sys.argv[2:])
usage = lambda who: resource.getrusage(who).ru_maxrss / 1024
json.dump({"exit_code": code, "peak_rss_main_mib": usage(resource.RUSAGE_SELF),
           "peak_rss_largest_worker_mib": usage(resource.RUSAGE_CHILDREN)}, open(sys.argv[1], "w"))
"""


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser()
    p.add_argument("--policy", default="random", help="a bundle, or random (the experiments presets' AMPLIFY)")
    add_metaworld_eval_arguments(p, seeds=3)
    p.add_argument("--max-env-steps", type=int, default=40)
    p.add_argument("--before", default=None, help="another checkout whose `eval policy` is measured too")
    return p.parse_args()


def arm(a: argparse.Namespace, checkout: Path, out: Path) -> tuple[dict, dict]:
    """``eval policy`` of ``checkout`` in its own process: its peak RSS and seconds, and its episodes."""
    report = out.with_suffix(".json")
    policy = str(Path(a.policy).resolve())
    seconds = run_eval_policy(
        checkout, ["-c", _WRAPPER, str(report)], a, policy, out, max_env_steps=a.max_env_steps, video=False
    )
    return {**json.loads(report.read_text()), "seconds": seconds}, task_episodes(out, a.tasks)


def main() -> None:
    # 1. Arguments and the policy.
    a = parse_args()
    keep = tempfile.TemporaryDirectory()
    if a.policy == "random":
        a.policy = random_bundle(Path(keep.name))
    # 2. Today's arm, then the other checkout's on the same episodes.
    with tempfile.TemporaryDirectory() as tmp:
        today, eps_today = arm(a, Path.cwd(), Path(tmp) / "today")
        out = {
            "policy": a.policy if "bundle" not in a.policy else "random AMPLIFY (experiments presets)",
            "tasks": len(a.tasks),
            "cameras": a.cameras,
            "seeds": a.seeds,
            "episodes": len(a.tasks) * len(a.cameras) * a.seeds,
            "max_env_steps": a.max_env_steps,
            "num_workers": a.num_workers,
            "batch_size": ev.DEFAULT_BATCH["metaworld"],
            "today": today,
        }
        if a.before:
            before, eps_before = arm(a, Path(a.before), Path(tmp) / "before")
            out.update(
                before_checkout=a.before,
                before=before,
                same_episodes=eps_before == eps_today,
                worker_memory_ratio=before["peak_rss_largest_worker_mib"] / today["peak_rss_largest_worker_mib"],
            )
    # 3. The JSON.
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
