"""The scripted LIBERO expert's success per task from the suite's init states.

    MUJOCO_GL=egl OMP_NUM_THREADS=1 .venv/bin/python scripts/experiments/libero_expert_success.py \
        --suite libero_object --inits 0-9 --out docs/benchmarks/libero_expert_success.json

Each episode: a new environment (as the evaluator's ``LiberoEpisode``: LIBERO re-samples its fixtures'
poses, such as the cabinet's, at every reset and the init state does not hold them, so in a reused
environment an episode depends on the ones run before it), the init state, LIBERO's 5 settling steps
(gripper open), then the expert for at most the paper's 500 control steps; success = the task's
predicate. Renders at 16 px (the expert reads
no pixels). Prints one line per episode; writes per-task success and steps as JSON after every
episode (a stopped run keeps what it finished), with the regrasps each took (a bowl's wall that
slipped out of the fingers). ``--expert '{"regrasps": 0}'`` runs it with other settings of
``LiberoExpertConfig`` (the ablations in RESULTS).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path


def parse_inits(text: str) -> list[int]:
    """ "0-4" -> [0, 1, 2, 3, 4]; "1,3,5-6" -> [1, 3, 5, 6]."""
    out = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out.extend(range(int(lo), int(hi or lo) + 1))
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--suite", default="libero_object")
    p.add_argument("--tasks", default=None, help="comma-separated task indices (default: all)")
    p.add_argument("--inits", default="0-9", help="init states: a range and/or a list, e.g. 0-9 or 1,2,5-7")
    p.add_argument(
        "--expert", default="{}", help="expert settings as JSON, e.g. '{\"regrasps\": 0}' (LiberoExpertConfig)"
    )
    p.add_argument("--out", default=None)
    args = p.parse_args()
    from libero.libero import benchmark, get_libero_path
    from libero.libero.envs import OffScreenRenderEnv

    from amplify_wm.config import atomic_write_text
    from amplify_wm.sim.libero_expert import LiberoExpertConfig, LiberoPickPlaceExpert
    from policy.libero_eval import (
        PAPER_MAX_STEPS,
        LiberoEvalConfig,
        check_expert_task,
        load_init_states,
        require_libero,
        start_episode,
    )

    require_libero()
    suite = benchmark.get_benchmark_dict()[args.suite]()
    tasks = [int(t) for t in args.tasks.split(",")] if args.tasks else list(range(suite.n_tasks))
    inits = parse_inits(args.inits)
    settings = json.loads(args.expert)
    cfg = LiberoExpertConfig(**settings)  # an unknown setting is a TypeError here, before any environment
    result, t0 = {"suite": args.suite, "inits": inits, "expert": settings, "tasks": {}}, time.perf_counter()
    for i in tasks:  # every task checked first: one the expert cannot do stops the run in one line
        check_expert_task(suite.get_task(i))
    for i in tasks:
        task = suite.get_task(i)
        bddl = os.path.join(get_libero_path("bddl_files"), task.problem_folder, task.bddl_file)
        states = load_init_states(Path(get_libero_path("init_states")) / task.problem_folder / task.init_states_file)
        episodes = []
        for s in inits:
            env = OffScreenRenderEnv(bddl_file_name=bddl, camera_heights=16, camera_widths=16)
            env.seed(0)
            obs = start_episode(env, states[s], LiberoEvalConfig.settle_steps, task.name)
            expert, done, step = LiberoPickPlaceExpert(env, cfg), False, 0
            for step in range(1, PAPER_MAX_STEPS + 1):
                obs, _, done, _ = env.step(expert.act(obs))
                if done:
                    break
            env.close()
            regrasps = max(len(expert.tried) - 1, 0)  # a hollow object's wall taken again after it slipped
            episodes.append({"init": s, "success": bool(done), "steps": step, "regrasps": regrasps})
            print(i, task.name, "init", s, "success", done, "steps", step, "regrasps", regrasps, flush=True)
            result["tasks"][task.name] = {
                "success_rate": sum(e["success"] for e in episodes) / len(episodes),
                "episodes": episodes,
            }
            result["wall_s"] = round(time.perf_counter() - t0, 1)
            if args.out:
                atomic_write_text(Path(args.out), json.dumps(result, indent=2))
    print(json.dumps({t: r["success_rate"] for t, r in result["tasks"].items()}))


if __name__ == "__main__":
    main()
