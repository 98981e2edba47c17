"""Parameter counts of the paper-scale presets, as JSON.

    .venv/bin/python benchmarks/param_counts.py

Each model is built from its preset on the ``meta`` device (no memory, no weights read), with the
fields its stage derives filled in as the paper's LIBERO setting gives them: the paper tokenizer's
vocabulary (1920 codes, 15 per window, 768-d code vectors), T5-small's 512-d text embedding
(forward model and regressor), LIBERO's 9-d proprio (7 joints + 2 gripper) and 7-d actions
(inverse model). The ResNet-18 is built without ImageNet weights (the same shapes). The AVDC-size
video model takes the experiments tokenizer's 128-d codes and MiniLM's 384-d tokens, as trained.

Per model: ``total`` parameters, ``frozen`` ones (the frozen ResNet-18 image encoder),
``trainable``, and ``compared`` - the count set against the published one (``published``: the
paper's Table "Hyperparameters"; for the video model AVDC's UnetMW, 201,087,649) as ``ratio``. ``compared`` is
the total, except for the inverse model, whose 57M leaves out the frozen image encoder (the
reference's ``InverseDynamics`` module reads image tokens from a separate encoder; the forward
model's 70M includes it - see docs/RESULTS.md "Parameter counts").
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

T5_SMALL_DIM = 512  # the paper's text embedding (T5-small's width; the preset's text.name t5)
LIBERO_PROPRIO_DIM, LIBERO_ACTION_DIM = 9, 7  # amplify_wm.data.libero: 7 joints + 2 gripper; 7-d actions
EXPERIMENTS_CODE_DIM = 128  # the experiments tokenizer's width (configs/tokenizer/experiments.yaml)
PAPER = {"tokenizer": 31e6, "forward": 70e6, "inverse": 57e6}  # paper Table "Hyperparameters"
AVDC_METAWORLD = 201_087_649  # AVDC's UnetMW (flow-diffusion/AVDC 176fbe1), counted by instantiating it


def _no_weights(vision):
    return dataclasses.replace(vision, vision_weights="none")  # same shapes, nothing to read


def paper_models() -> dict[str, torch.nn.Module]:
    """The paper presets' models (and the AVDC-size video model), built on the meta device."""
    from amplify_wm.commands.forward import TrainForwardConfig, TrainRegressorConfig
    from amplify_wm.commands.tokenizer import TrainTokenizerConfig, with_view_names
    from amplify_wm.config import load_config
    from amplify_wm.models.forward import ForwardModel, TrackRegressor
    from amplify_wm.models.tokenizer import MotionTokenizer
    from policy.inverse import InverseDynamics
    from policy.train import TrainInverseConfig
    from video_diffusion.model import VideoDiffusion
    from video_diffusion.train import TrainVideoConfig

    def preset(cls, path):
        return load_config(cls, ROOT / path, [])

    with torch.device("meta"):
        tok = MotionTokenizer(with_view_names(preset(TrainTokenizerConfig, "configs/tokenizer/paper.yaml")).model)
        vocab = dict(codebook_size=tok.codebook_size, code_length=tok.config.codes, code_dim=tok.config.hidden)
        fwd = preset(TrainForwardConfig, "configs/forward/paper.yaml").model
        fwd = dataclasses.replace(fwd, cond=dataclasses.replace(_no_weights(fwd.cond), text_dim=T5_SMALL_DIM), **vocab)
        reg = preset(TrainRegressorConfig, "configs/regressor/paper.yaml").model
        reg = dataclasses.replace(reg, cond=dataclasses.replace(_no_weights(reg.cond), text_dim=T5_SMALL_DIM))
        inv = preset(TrainInverseConfig, "configs/inverse/paper.yaml").model
        inv = dataclasses.replace(
            inv, vision=_no_weights(inv.vision), proprio_dim=LIBERO_PROPRIO_DIM, action_dim=LIBERO_ACTION_DIM, **vocab
        )
        video = preset(TrainVideoConfig, "configs/video/avdc.yaml").model
        return {
            "tokenizer": tok,
            "forward": ForwardModel(fwd),
            "regressor": TrackRegressor(reg),
            "inverse": InverseDynamics(inv),
            "video_avdc": VideoDiffusion(dataclasses.replace(video, code_dim=EXPERIMENTS_CODE_DIM)),
        }


def counts(model: torch.nn.Module) -> dict[str, int]:
    total = sum(p.numel() for p in model.parameters())
    frozen = sum(p.numel() for p in model.parameters() if not p.requires_grad)
    return {"total": total, "frozen": frozen, "trainable": total - frozen}


def paper_counts() -> dict[str, dict]:
    """{preset: {total, frozen, trainable, compared, published, ratio}} for every paper-scale preset."""
    out = {}
    for name, model in paper_models().items():
        row = counts(model)
        row["compared"] = row["trainable"] if name == "inverse" else row["total"]
        paper = PAPER.get(name, AVDC_METAWORLD if name == "video_avdc" else None)
        if paper is not None:
            row.update(published=int(paper), ratio=round(row["compared"] / paper, 4))
        out[name] = row
    return out


if __name__ == "__main__":
    print(json.dumps(paper_counts(), indent=2))
