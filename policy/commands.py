"""The policy branch's ``amplify-wm`` commands (found through the ``amplify_wm.commands`` entry point).

``COMMANDS`` maps command words to their config class; ``dispatch`` runs one. Imports of the
heavy modules happen inside ``dispatch``, so ``amplify-wm --help`` stays fast. ``bundle policy``,
a few lines over ``policy.bundle.save_bundle``, is written here; the others' modules are named
in ``dispatch``.

    amplify-wm train inverse --config configs/inverse/tiny.yaml [--resume] [--key value ...]
    amplify-wm bundle policy --tokenizer T --forward F --inverse I --out DIR   (BC: --inverse only)
    amplify-wm eval policy   --config configs/eval/fast.yaml --policy <bundle dir | expert>
    amplify-wm data libero   --suite libero_object --episodes 20 --out_dir data/libero_object
    amplify-wm experiment policy --config configs/experiments/few_shot.yaml
        (likewise in_distribution, zero_shot, video_scaling)
"""

from __future__ import annotations

import dataclasses
import json

from amplify_wm.errors import InputError
from policy.bundle import BUNDLE_JSON, SIM_HZ, save_bundle
from policy.ensemble import ExecutionConfig
from policy.evaluate import EvalPolicyConfig
from policy.experiments.config import ExperimentConfig
from policy.libero_data import LiberoDataConfig
from policy.train import TrainInverseConfig


@dataclasses.dataclass
class BundlePolicyConfig:
    """``amplify-wm bundle policy``: assemble one policy directory from trained stages (checked)."""

    inverse: str = ""  # inverse model (run folder or model dir)
    tokenizer: str | None = None  # the tokenizer both were trained with (AMPLIFY; none for BC)
    forward: str | None = None  # forward model (AMPLIFY; none for BC)
    out: str = "runs/policy/bundle"
    frame_stride: int = 4  # simulator steps per action: the data's frame_stride (Meta-World 4 = 20 Hz)
    sim_hz: float = SIM_HZ  # the data's simulator rate (Meta-World 80; LIBERO 20 with frame_stride 1)
    execution: ExecutionConfig = dataclasses.field(default_factory=ExecutionConfig)  # defaults stored in the bundle

    def __post_init__(self):
        if self.frame_stride < 1:
            raise ValueError(f"frame_stride must be >= 1, got {self.frame_stride}")
        if not self.sim_hz > 0:
            raise ValueError(f"sim_hz must be > 0, got {self.sim_hz}")


def bundle_policy(cfg: BundlePolicyConfig) -> dict:
    """``amplify-wm bundle policy``: ``save_bundle`` of the given stages; what it wrote."""
    if not cfg.inverse:  # checked here, not in __post_init__: `--help` builds the default config
        raise InputError("--inverse is required (the inverse model's run folder or model dir)")
    out = save_bundle(cfg.out, cfg.tokenizer, cfg.forward, cfg.inverse, cfg.frame_stride, cfg.execution, cfg.sim_hz)
    desc = json.loads((out / BUNDLE_JSON).read_text())
    return {"out": str(out), "kind": desc["kind"], "cameras": desc["cameras"], "chunk_size": desc["chunk_size"]}


COMMANDS: dict[tuple[str, ...], type] = {
    ("train", "inverse"): TrainInverseConfig,
    ("bundle", "policy"): BundlePolicyConfig,
    ("eval", "policy"): EvalPolicyConfig,
    ("experiment", "policy"): ExperimentConfig,
    ("data", "libero"): LiberoDataConfig,
}


def dispatch(cmd: tuple[str, ...], cfg):
    if cmd == ("train", "inverse"):
        from policy.train import train_inverse

        return train_inverse(cfg)
    if cmd == ("bundle", "policy"):
        return bundle_policy(cfg)
    if cmd == ("eval", "policy"):
        from policy.evaluate import evaluate_policy

        return evaluate_policy(cfg)
    if cmd == ("data", "libero"):
        from policy.libero_data import generate_libero_dataset

        return generate_libero_dataset(cfg)
    if cmd == ("experiment", "policy"):
        from policy.experiments.run import run_experiment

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
