"""Load a policy bundle and act in Meta-World for a few control steps.

    python examples/run_policy.py --policy runs/policy/amplify --task button-press --steps 20

The bundle comes from ``amplify-wm bundle policy`` (AMPLIFY: tokenizer + forward + inverse; or
behaviour cloning: inverse only). The policy takes one observation dict for a batch of
environments (here one) and returns one action per environment each control step; the
environment holds each action for ``frame_stride`` simulator steps (4 in Meta-World: 20 Hz), as
the training data was recorded. Prints one JSON line: steps taken, success, the action shape and
range, and the shape of the tracks decoded from the latest plan (AMPLIFY only).
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from amplify_wm.sim.metaworld_env import MetaWorldEnv
from policy import AmplifyPolicy, episode_seeds


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--policy", required=True, help="policy bundle directory (amplify-wm bundle policy)")
    parser.add_argument("--task", default="button-press", help="Meta-World task (without -v3)")
    parser.add_argument("--camera", default=None, help="simulator camera to render (default: the bundle's camera)")
    parser.add_argument("--steps", type=int, default=20, help="control steps at most (Meta-World's limit: 125)")
    parser.add_argument(
        "--seed", type=int, default=None, help="episode seed (default: the evaluation protocol's first)"
    )
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args(argv)

    # 1. The policy: the bundle says which cameras, image size and action rate it was trained with.
    policy = AmplifyPolicy.from_pretrained(args.policy, device=args.device)
    if args.camera is not None and len(policy.cameras) != 1:
        parser.error(f"--camera: the policy takes {len(policy.cameras)} cameras {policy.cameras}")
    cameras = [args.camera] if args.camera else policy.cameras  # simulator cameras, in the policy's order

    # 2. The environment, at the bundle's image size and action rate. Evaluation seeds come from
    #    base 9, disjoint from the recorded datasets' (policy.evaluate.episode_seeds).
    seed = episode_seeds(9, args.task, 1)[0] if args.seed is None else args.seed
    env = MetaWorldEnv(
        args.task, cameras=cameras, image_size=policy.image_size, frame_stride=policy.frame_stride, seed=seed
    )
    try:
        raw = env.reset(seed)
        policy.reset(n_envs=1)
        actions, success = [], False
        # 3. The control loop: one observation dict (a batch of one environment) per step.
        for _ in range(args.steps):
            obs = {
                "images": {name: env.render_rgb(cam)[None] for name, cam in zip(policy.cameras, cameras)},  # (1 H W 3)
                "proprio": env.proprio(raw)[None],  # (1 4): end-effector xyz + gripper
                "instruction": [env.instruction],
            }
            action = policy.select_action(obs)[0].cpu().numpy()  # (a)
            actions.append(action)
            raw, success, done = env.step(action)
            if success or done:
                break
    finally:
        env.close()

    acts = np.stack(actions)  # (steps a)
    result = {
        "task": args.task,
        "instruction": env.instruction,
        "seed": seed,
        "cameras": cameras,
        "steps": len(actions),
        "success": bool(success),
        "action_shape": list(acts.shape),
        "action_min": float(acts.min()),
        "action_max": float(acts.max()),
        "tracks_shape": None if policy.last_tracks is None else list(policy.last_tracks.shape),  # (b v t n 2)
    }
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
