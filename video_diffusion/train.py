"""``amplify-wm train video``: the motion-conditioned video diffusion model, or the text-only baseline.

The video model learns on the frozen tokenizer's codes of the true tracks (AMPLIFY), or on text
alone (``model.use_motion false``: the AVDC baseline), through the one trainer.

    amplify-wm train video --config configs/video/tiny.yaml [--resume] [--key value ...]
"""

from __future__ import annotations

import dataclasses
import logging

import torch

from amplify_wm.config import ConfigError, derive_field, to_dict
from amplify_wm.data.dataset import DataConfig
from amplify_wm.models.encoders import TextEncoderConfig, resolve_text_config
from amplify_wm.models.tokenizer import load_tokenizer
from amplify_wm.pretrained import bind_tokenizer
from amplify_wm.training.runs import train_stage
from amplify_wm.training.trainer import TrainConfig, seed_everything
from video_diffusion.data import make_clips
from video_diffusion.model import VideoDiffusion, VideoDiffusionConfig
from video_diffusion.text import TextTokenCache

log = logging.getLogger(__name__)


def _avdc_train() -> TrainConfig:
    """AVDC's optimisation: Adam 1e-4, no weight decay, gradient clipping 1.0, EMA 0.999."""
    return TrainConfig(lr=1e-4, weight_decay=0.0, clip_grad=1.0, ema=True, ema_decay=0.999, batch_size=16, grad_accum=1)


@dataclasses.dataclass
class TrainVideoConfig:
    """``amplify-wm train video``: the motion-conditioned (or text-only) video diffusion model."""

    data: DataConfig = dataclasses.field(default_factory=DataConfig)
    tokenizer: str | None = "runs/tokenizer/tiny"  # the frozen tokenizer of the motion codes; null for text only
    # Token states of T5 where its weights are here (the paper's), else of the offline MiniLM; the
    # checkpoint records which (``text.name`` resolved), and RESULTS and the report name it.
    text: TextEncoderConfig = dataclasses.field(default_factory=lambda: TextEncoderConfig(name="auto"))
    # horizon comes from the data; text_dim, max_text_tokens from the text encoder; codebook_size,
    # code_length, code_dim and the tokenizer's path and fingerprint from the tokenizer (a
    # conflicting value set by hand is an error).
    model: VideoDiffusionConfig = dataclasses.field(default_factory=VideoDiffusionConfig)
    train: TrainConfig = dataclasses.field(default_factory=_avdc_train)
    cache_dir: str = "runs/cache"
    out_dir: str = "runs/video"


def resolve_model_config(cfg: TrainVideoConfig, text_dim: int, tokenizer) -> VideoDiffusionConfig:
    """The model config with everything the data, text encoder and tokenizer fix filled in (checked)."""
    m = cfg.model
    if cfg.data.sample_views != 1:
        raise ConfigError(
            f"the video model renders one camera: data needs one view per sample (views "
            f"{cfg.data.views}: set data.view_samples true or name one view)"
        )
    if m.use_motion and not cfg.tokenizer:
        raise ConfigError(
            "model.use_motion is true: set tokenizer to the frozen motion tokenizer's folder "
            "(or model.use_motion false for the text-only baseline)"
        )
    if not m.use_motion and cfg.tokenizer:
        raise ConfigError("model.use_motion is false (text only): set tokenizer null, this model reads no codes")
    m = derive_field(m, "horizon", cfg.data.horizon, "model")
    m = derive_field(m, "text_dim", text_dim, "model")
    m = derive_field(m, "max_text_tokens", cfg.text.max_length, "model")
    if tokenizer is not None:
        tok, fp = tokenizer
        m = bind_tokenizer(m, tok, fp, cfg.tokenizer, 1, cfg.data.horizon)  # one view per sample
    return m


def build_video_model(cfg: TrainVideoConfig):
    """Steps 1-2 of training (the precision benchmark builds its model the same way):
    (cfg with the text encoder and model config resolved, the seeded model, the text cache, the tokenizer or None)."""
    # 1. The frozen tokenizer and text encoder fix the conditioning's vocabulary and width.
    cfg = dataclasses.replace(cfg, text=resolve_text_config(cfg.text))  # auto -> t5 or minilm, as stored
    tokenizer = load_tokenizer(cfg.tokenizer) if cfg.model.use_motion and cfg.tokenizer else None
    text = TextTokenCache(cfg.text, cfg.cache_dir)
    model_cfg = resolve_model_config(cfg, text.dim, tokenizer)
    cfg = dataclasses.replace(cfg, model=model_cfg)
    # 2. The model (seeded) with the tokenizer's code vectors.
    seed_everything(cfg.train.seed)
    model = VideoDiffusion(model_cfg)
    tok = tokenizer[0] if tokenizer else None
    if tok is not None:
        model.set_code_table(tok.code_table())
    return cfg, model, text, tok


def train_video(cfg: TrainVideoConfig) -> dict:
    from accelerate import PartialState

    cfg, model, text, tok = build_video_model(cfg)
    model_cfg = cfg.model
    if tok is not None:
        tok.to(PartialState(cpu=not torch.cuda.is_available()).device)  # codes are encoded on the accelerator
    # 3. Clips of both splits through the one pipeline; then the generic trainer.
    train_set = make_clips(cfg.data, "train", model_cfg, text, cfg.cache_dir, tok)
    val_set = make_clips(cfg.data, "val", model_cfg, text, cfg.cache_dir, tok) if cfg.data.val_fraction else None
    n_params = sum(p.numel() for p in model.parameters())
    log.info(
        "video model (%s): %.2fM parameters, %d training clips",
        "text + motion" if model_cfg.use_motion else "text only",
        n_params / 1e6,
        len(train_set),
    )
    return train_stage(model, train_set, val_set, cfg, {"data": to_dict(cfg.data), "text": to_dict(cfg.text)})
