"""The policy branch's ``amplify-wm`` commands (found through the ``amplify_wm.commands`` entry point).

``COMMANDS`` maps command words to their config class; ``dispatch`` runs one. Imports of the
heavy modules happen inside ``dispatch``, so ``amplify-wm --help`` stays fast.

    amplify-wm train inverse --config configs/inverse/tiny.yaml [--resume] [--key value ...]
    amplify-wm bundle policy --tokenizer T --forward F --inverse I --out DIR   (BC: --inverse only)
    amplify-wm eval policy   --config configs/eval/fast.yaml --policy <bundle dir | expert>
    amplify-wm data libero   --suite libero_object --episodes 20 --out_dir data/libero_object
    amplify-wm experiment policy --config configs/experiments/few_shot.yaml   (in_distribution, zero_shot, video_scaling)
"""

from __future__ import annotations

from policy.evaluate import EvalPolicyConfig
from policy.libero_data import LiberoDataConfig
from policy.experiments import ExperimentConfig
from policy.policy import BundlePolicyConfig
from policy.stages import TrainInverseConfig

COMMANDS: dict[tuple[str, ...], type] = {
    ("train", "inverse"): TrainInverseConfig,
    ("bundle", "policy"): BundlePolicyConfig,
    ("eval", "policy"): EvalPolicyConfig,
    ("experiment", "policy"): ExperimentConfig,
    ("data", "libero"): LiberoDataConfig,
}


def dispatch(cmd: tuple[str, ...], cfg):
    if cmd == ("train", "inverse"):
        from policy.stages import train_inverse

        return train_inverse(cfg)
    if cmd == ("bundle", "policy"):
        from policy.policy import bundle_policy

        return bundle_policy(cfg)
    if cmd == ("eval", "policy"):
        from policy.evaluate import evaluate_policy

        return evaluate_policy(cfg)
    if cmd == ("data", "libero"):
        from policy.libero_data import generate_libero_dataset

        return generate_libero_dataset(cfg)
    if cmd == ("experiment", "policy"):
        from policy.experiments import run_experiment

        return run_experiment(cfg)
    raise KeyError(f"policy has no command {' '.join(cmd)!r}")


# The main job (`amplify-wm run`) runs this branch's part when its config names it (branches.policy).
MAIN_JOB_NAME = "policy"


def main_job_config(spec: dict):
    """``branches.policy`` of the main job, checked (an unknown key is an error)."""
    from amplify_wm.config import build_config
    from policy.main_job import MainPolicyConfig

    return build_config(MainPolicyConfig, spec, "branches.policy.")


def main_job(cfg, ctx):
    from policy.main_job import main_job as run

    return run(cfg, ctx)
