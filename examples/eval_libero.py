"""Evaluate a policy bundle in LIBERO from its fixed init states (needs LIBERO and its assets).

    LIBERO_CONFIG_PATH=~/.libero python examples/eval_libero.py --policy runs/policy/libero \
        --suite libero_10 --episodes 20 --out runs/eval_libero/libero_10.json

The protocol of LIBERO's own evaluation and the paper's (``policy.libero_eval``): each task starts
from its init states (``init_states/<problem folder>/<task>.pruned_init``), 5 zero actions let
the objects settle, then at most 600 control steps; success = the task's predicate (the env's
``done``). The policy must take LIBERO's cameras (``agentview``, ``eye_in_hand``) and act every
control step (LIBERO records one frame per step: bundle it with ``--frame_stride 1``). Without
the ``libero`` package, ``LIBERO_CONFIG_PATH`` or the assets, it stops with an error naming what
is missing before anything is loaded. Prints one JSON line: success per task and the mean.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from policy import AmplifyPolicy, LiberoEvalConfig, rollout
from policy.libero_eval import LIBERO_SUITES, episode_specs, require_libero


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--policy", required=True, help="policy bundle directory (amplify-wm bundle policy)")
    parser.add_argument("--suite", default="libero_10", choices=LIBERO_SUITES)
    parser.add_argument("--tasks", type=int, nargs="*", default=None, help="task indices in the suite (default: all)")
    parser.add_argument("--episodes", type=int, default=20, help="init states per task (LIBERO ships 50)")
    parser.add_argument("--first_init", type=int, default=0)
    parser.add_argument("--init_states_dir", default=None, help="default: LIBERO's get_libero_path('init_states')")
    parser.add_argument("--workers", type=int, default=2, help="rollout processes (0 = in this process)")
    parser.add_argument("--out", default=None, help="also write the result as JSON here")
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args(argv)

    # 1. LIBERO first: a missing package, config or asset folder is named before any model loads.
    require_libero()
    from libero.libero import benchmark

    suite = benchmark.get_benchmark_dict()[args.suite]()

    # 2. The policy, and the evaluation at its cameras and image size.
    policy = AmplifyPolicy.from_pretrained(args.policy, device=args.device)
    if policy.frame_stride != 1:
        parser.error(f"the bundle acts every {policy.frame_stride} simulator steps; LIBERO data has one frame per "
                     "control step: re-bundle with `amplify-wm bundle policy ... --frame_stride 1`")  # fmt: skip
    cfg = LiberoEvalConfig(suite=args.suite, tasks=args.tasks, episodes=args.episodes, first_init=args.first_init,
                           cameras=list(policy.cameras), image_size=tuple(policy.image_size),
                           init_states_dir=args.init_states_dir)  # fmt: skip

    # 3. Every task's episodes stepped together, one batched policy call per control step.
    per_task = {}
    for task in cfg.tasks if cfg.tasks is not None else range(suite.n_tasks):
        inits = list(range(cfg.first_init, cfg.first_init + cfg.episodes))
        records = rollout(policy, episode_specs(cfg, task, inits, policy.cameras), num_workers=args.workers)
        per_task[suite.get_task(task).name] = sum(r.success for r in records) / len(records)

    result = {"suite": args.suite, "episodes_per_task": cfg.episodes, "max_env_steps": cfg.max_env_steps,
              "success": per_task, "mean_success": sum(per_task.values()) / len(per_task)}  # fmt: skip
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(result, indent=2))
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
