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
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main() -> None:
    from amplify_wm.sim.metaworld_env import AVDC_TASKS

    p = argparse.ArgumentParser()
    p.add_argument(
        "--policy",
        default="expert",
        help="expert, a bundle, random: the experiments presets' AMPLIFY with seeded random weights "
        "(benchmarks/bench_policy.py), which fails every episode, so each runs its 500 steps; or "
        "trained-world: the trained experiments tokenizer and forward model with a random inverse "
        "model (realistic plans; random weights plan the same codes at every step)",
    )
    p.add_argument("--tasks", nargs="+", default=list(AVDC_TASKS))
    p.add_argument("--cameras", nargs="+", default=["corner", "corner2", "corner3"])
    p.add_argument("--seeds", type=int, default=1)
    p.add_argument("--num-workers", type=int, default=2)
    p.add_argument("--video-episodes", type=int, default=4)
    p.add_argument("--before", default=None, help="another checkout whose `eval policy` is timed too")
    a = p.parse_args()

    import policy.evaluate as ev

    sys.path.insert(0, str(Path(__file__).parent))  # the other benchmarks, beside this file
    from bench_rollouts import peak_rss_mib

    keep = tempfile.TemporaryDirectory()
    if a.policy in ("random", "trained-world"):
        from bench_policy import build_stages

        from policy.bundle import save_bundle

        world = (Path("runs/tokenizer/experiments/model"), Path("runs/forward/experiments/model"))
        dirs, _ = build_stages(
            "experiments", Path(keep.name), use_codes=True, world=world if a.policy == "trained-world" else None
        )
        label = {
            "random": "random AMPLIFY (experiments presets)",
            "trained-world": "trained tokenizer and forward model (runs/*/experiments), random inverse model",
        }[a.policy]
        a.policy = str(save_bundle(Path(keep.name) / "bundle", dirs["tokenizer"], dirs["forward"], dirs["inverse"]))
    else:
        label = a.policy

    def run(packed: bool, out: Path) -> tuple[dict, float]:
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
            t0 = time.perf_counter()
            result = ev.evaluate_policy(cfg)
            return result, time.perf_counter() - t0
        finally:
            ev.task_specs = real

    def before(out: Path) -> float:
        cmd = [
            sys.executable,
            "-m",
            "amplify_wm.cli",
            "eval",
            "policy",
            "--policy",
            a.policy,
            "--tasks",
            json.dumps(a.tasks),
            "--cameras",
            json.dumps(a.cameras),
            "--seeds",
            str(a.seeds),
            "--num_workers",
            str(a.num_workers),
            "--video_episodes",
            str(a.video_episodes),
            "--progress",
            "false",
            "--out_dir",
            str(out),
        ]
        t0 = time.perf_counter()
        subprocess.run(
            cmd,
            cwd=a.before,
            check=True,
            stdout=subprocess.DEVNULL,
            env={**os.environ, "PYTHONPATH": str(Path(a.before).resolve())},
        )
        return time.perf_counter() - t0

    extra = {}
    with tempfile.TemporaryDirectory() as tmp:
        if a.before:
            t_before = before(Path(tmp) / "before")
        base, t_base = run(False, Path(tmp) / "baseline")
        packed, t_packed = run(True, Path(tmp) / "packed")

        def episodes(root: str) -> dict:
            return {t: json.loads((Path(tmp) / root / "tasks" / f"{t}.json").read_text())["episodes"] for t in a.tasks}

        same = episodes("baseline") == episodes("packed")
        if a.before:
            n = base["episodes"]
            extra = {
                "before_checkout": a.before,
                "before_seconds": t_before,
                "before_rollouts_per_min": 60 * n / t_before,
                "speedup_vs_before": t_before / t_packed,
                "same_episodes_as_before": episodes("before") == episodes("packed"),
            }
    n = base["episodes"]
    print(
        json.dumps(
            {
                **extra,
                "policy": label,
                "tasks": len(a.tasks),
                "cameras": a.cameras,
                "seeds": a.seeds,
                "rollouts": n,
                "num_workers": a.num_workers,
                "batch_size": ev.DEFAULT_BATCH["metaworld"],
                "baseline_seconds": t_base,
                "packed_seconds": t_packed,
                "baseline_rollouts_per_min": 60 * n / t_base,
                "packed_rollouts_per_min": 60 * n / t_packed,
                "speedup": t_base / t_packed,
                "same_episodes": same,
                "success_rate": {"baseline": base["mean_success"], "packed": packed["mean_success"]},
                **peak_rss_mib(),
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
