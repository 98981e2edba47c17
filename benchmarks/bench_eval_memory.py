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
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# Runs the CLI in this process and writes its peak RSS and its largest child's (the rollout workers).
_WRAPPER = """
import json, resource, sys
from amplify_wm.cli import main
code = main(sys.argv[2:])
usage = lambda who: resource.getrusage(who).ru_maxrss / 1024
json.dump({"exit_code": code, "peak_rss_main_mib": usage(resource.RUSAGE_SELF),
           "peak_rss_largest_worker_mib": usage(resource.RUSAGE_CHILDREN)}, open(sys.argv[1], "w"))
"""


def main() -> None:
    from amplify_wm.sim.metaworld_env import AVDC_TASKS

    p = argparse.ArgumentParser()
    p.add_argument("--policy", default="random", help="a bundle, or random (the experiments presets' AMPLIFY)")
    p.add_argument("--tasks", nargs="+", default=list(AVDC_TASKS))
    p.add_argument("--cameras", nargs="+", default=["corner", "corner2", "corner3"])
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--max-env-steps", type=int, default=40)
    p.add_argument("--num-workers", type=int, default=2)
    p.add_argument("--before", default=None, help="another checkout whose `eval policy` is measured too")
    a = p.parse_args()

    sys.path.insert(0, str(Path(__file__).parent))  # the other benchmarks, beside this file
    import policy.evaluate as ev

    keep = tempfile.TemporaryDirectory()
    if a.policy == "random":
        from bench_policy import build_stages

        from policy.bundle import save_bundle

        dirs, _ = build_stages("experiments", Path(keep.name), use_codes=True)
        a.policy = str(save_bundle(Path(keep.name) / "bundle", dirs["tokenizer"], dirs["forward"], dirs["inverse"]))

    def arm(checkout: Path, out: Path) -> dict:
        report = out.with_suffix(".json")
        cmd = [
            sys.executable,
            "-c",
            _WRAPPER,
            str(report),
            "eval",
            "policy",
            "--policy",
            str(Path(a.policy).resolve()),
            "--tasks",
            json.dumps(a.tasks),
            "--cameras",
            json.dumps(a.cameras),
            "--seeds",
            str(a.seeds),
            "--max_env_steps",
            str(a.max_env_steps),
            "--num_workers",
            str(a.num_workers),
            "--video",
            "false",
            "--progress",
            "false",
            "--out_dir",
            str(out),
        ]
        t0 = time.perf_counter()
        subprocess.run(
            cmd,
            cwd=checkout,
            check=True,
            stdout=subprocess.DEVNULL,
            env={**os.environ, "PYTHONPATH": str(checkout.resolve())},
        )
        result = {**json.loads(report.read_text()), "seconds": time.perf_counter() - t0}
        episodes = {t: json.loads((out / "tasks" / f"{t}.json").read_text())["episodes"] for t in a.tasks}
        return result, episodes

    with tempfile.TemporaryDirectory() as tmp:
        today, eps_today = arm(Path.cwd(), Path(tmp) / "today")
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
            before, eps_before = arm(Path(a.before), Path(tmp) / "before")
            out.update(
                before_checkout=a.before,
                before=before,
                same_episodes=eps_before == eps_today,
                worker_memory_ratio=before["peak_rss_largest_worker_mib"] / today["peak_rss_largest_worker_mib"],
            )
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
