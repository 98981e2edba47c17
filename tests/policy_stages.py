"""Tiny tokenizer / forward / inverse model directories for the policy tests (seeded, untrained)."""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path

import torch

from amplify_wm.config import to_dict
from amplify_wm.data.dataset import DataConfig
from amplify_wm.models.encoders import TextEncoderConfig
from amplify_wm.models.forward import ConditioningConfig, ForwardConfig, ForwardModel
from amplify_wm.models.tokenizer import MotionTokenizer, TokenizerConfig
from amplify_wm.pretrained import fingerprint
from policy.inverse import InverseConfig, InverseDynamics, VisionConfig

CNN = dict(vision_weights="none", vision_frozen=False, vision_arch="cnn", vision_width=16)


class HashTextEncoder:
    """A stand-in for the 5 s MiniLM load: a deterministic 384-d vector per instruction."""

    dim = 384
    device = torch.device("cpu")
    signature = "hash-test"

    def encode(self, texts: list[str]) -> torch.Tensor:
        rows = []
        for t in texts:
            seed = int(hashlib.sha256(t.encode()).hexdigest()[:8], 16)
            rows.append(torch.randn(self.dim, generator=torch.Generator().manual_seed(seed)))
        return torch.stack(rows)


def data_extra(views=("corner",), image_size=(128, 128), view_samples=False) -> dict:
    return {"data": to_dict(DataConfig(views=list(views), image_size=tuple(image_size), view_samples=view_samples))}


def make_tokenizer(path: Path, seed: int = 0, image_size=(128, 128)) -> Path:
    torch.manual_seed(seed)
    tok = MotionTokenizer(
        TokenizerConfig(
            hidden=16,
            layers=1,
            decoder_layers=1,
            heads=2,
            head_hidden=16,
            views=["corner"],
            image_size=image_size,
            dropout=0.0,
        )
    )
    tok.save_pretrained(path)
    return path


def make_forward(path: Path, tok_dir: Path, views=("corner",), image_size=(128, 128), seed: int = 0) -> Path:
    torch.manual_seed(seed)
    tok = MotionTokenizer.from_pretrained(tok_dir)
    cond = ConditioningConfig(num_views=len(views), image_size=tuple(image_size), text_dim=384, **CNN)
    cfg = ForwardConfig(
        cond=cond,
        codebook_size=tok.codebook_size,
        code_length=tok.config.codes,
        hidden=16,
        layers=1,
        heads=2,
        dropout=0.0,
        code_dim=16,
        tokenizer_path=str(tok_dir),
        tokenizer_fingerprint=fingerprint(tok_dir),
    )
    model = ForwardModel(cfg)
    model.set_code_table(tok.code_table())
    model.save_pretrained(path, extra={**data_extra(views, image_size), "text": to_dict(TextEncoderConfig())})
    return path


def make_inverse(
    path: Path,
    tok_dir: Path | None,
    views=("corner",),
    image_size=(128, 128),
    seed: int = 0,
    chunk_size: int = 4,
    **overrides,
) -> Path:
    torch.manual_seed(seed)
    vision = VisionConfig(num_views=len(views), image_size=tuple(image_size), **CNN)
    cfg = InverseConfig(
        vision=vision,
        chunk_size=chunk_size,
        hidden=16,
        layers=1,
        heads=2,
        dropout=0.0,
        code_dim=16,
        use_codes=tok_dir is not None,
    )
    if tok_dir is not None:
        tok = MotionTokenizer.from_pretrained(tok_dir)
        cfg = dataclasses.replace(
            cfg,
            codebook_size=tok.codebook_size,
            code_length=tok.config.codes,
            tokenizer_path=str(tok_dir),
            tokenizer_fingerprint=fingerprint(tok_dir),
        )
    cfg = dataclasses.replace(cfg, **overrides)
    model = InverseDynamics(cfg)
    if tok_dir is not None:
        model.set_code_table(tok.code_table())
    model.save_pretrained(path, extra=data_extra(views, image_size))
    return path


def make_stages(root: Path) -> dict[str, Path]:
    """A matching tokenizer, forward model and inverse model under ``root``."""
    tok = make_tokenizer(root / "tokenizer")
    return {
        "tokenizer": tok,
        "forward": make_forward(root / "forward", tok),
        "inverse": make_inverse(root / "inverse", tok),
    }
