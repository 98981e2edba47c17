"""Evaluate a policy bundle in LIBERO from its fixed init states (needs the `libero` extra).

    python examples/eval_libero.py --policy runs/policy/libero --suite libero_10 --out runs/eval_libero/libero_10

The same evaluation as ``amplify-wm eval policy --config configs/eval/libero.yaml``, from Python:
``EvalPolicyConfig(simulator="libero", libero=LiberoEvalConfig(...))`` and ``evaluate_policy``. The
protocol (``policy.libero_eval``): the paper's 500 control steps and 10 init states per task (1
for libero_90); LIBERO's init states and its 5 settling steps with the gripper open; success = the
task's predicate (the env's ``done``). The policy acts every control step on its own cameras
(``agentview``, ``eye_in_hand``): bundle it with ``--frame_stride 1 --sim_hz 20``. Without LIBERO
and its assets (``bash scripts/setup.sh libero``) it stops with an error naming what is missing
before anything is loaded. Prints one JSON line: success per task and the mean;
``<out>/results.json`` holds the standard errors and episodes.
"""

from __future__ import annotations

import argparse
import json

from policy import EvalPolicyConfig, LiberoEvalConfig, evaluate_policy
from policy.libero_eval import LIBERO_SUITES


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--policy", required=True, help="policy bundle directory (amplify-wm bundle policy)")
    parser.add_argument("--suite", default="libero_10", choices=LIBERO_SUITES)
    parser.add_argument("--tasks", type=int, nargs="*", default=None, help="task indices in the suite (default: all)")
    parser.add_argument(
        "--episodes",
        type=int,
        default=None,
        help="init states per task (LIBERO ships 50; default the paper's 10, libero_90: 1)",
    )
    parser.add_argument("--first_init", type=int, default=0)
    parser.add_argument("--init_states_dir", default=None, help="default: LIBERO's get_libero_path('init_states')")
    parser.add_argument("--workers", type=int, default=2, help="rollout processes (0 = in this process)")
    parser.add_argument("--out", default="runs/eval_libero", help="results folder (per-task JSON, results.json)")
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args(argv)

    libero = LiberoEvalConfig(
        suite=args.suite,
        tasks=args.tasks,
        episodes=args.episodes,
        first_init=args.first_init,
        init_states_dir=args.init_states_dir,
    )
    cfg = EvalPolicyConfig(
        policy=str(args.policy),
        simulator="libero",
        libero=libero,
        cameras=None,
        frame_stride=1,
        num_workers=args.workers,
        out_dir=args.out,
        device=args.device,
        progress=False,
    )
    out = evaluate_policy(cfg)  # LIBERO is checked first, then the policy, then every task's init states
    result = {
        "suite": args.suite,
        "episodes_per_task": libero.episodes,
        "max_env_steps": out["max_env_steps"],
        "success": {t: r["success_rate"] for t, r in out["tasks"].items()},
        "mean_success": out["mean_success"],
        "results": out["out"],
    }
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
