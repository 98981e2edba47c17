"""The one input pipeline of the forward model and the track regressor, for training and evaluation.

Shape legend: b - batch, v - views, t - track frames, n - points, l - codes, p - image tokens.

Both models see the same inputs (``ForwardDataset``): the window's frame (or its cached
frozen-encoder tokens), the cached instruction embedding, the frozen tokenizer's codes and the
ground-truth tracks.

Caches (``cache_dir``), each keyed by what produced it, so a change of encoder, tokenizer or data
makes a new one instead of reusing a stale one:
- instruction embeddings: one safetensors file per text encoder;
- frozen image tokens: one HDF5 file per (vision encoder weights, data, split);
- tokenizer codes: one HDF5 file per (tokenizer weights, data, split).
Codes and image tokens are encoded on the accelerator, each process its share, and joined into
one file written atomically (``build_sharded_cache``).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import torch

from amplify_wm.config import to_dict
from amplify_wm.data import keys
from amplify_wm.data.cache import CachedRows, build_sharded_cache
from amplify_wm.data.dataset import DataConfig, WindowDataset
from amplify_wm.data.hdf5 import open_h5
from amplify_wm.models.encoders import TextEmbeddingCache, TextEncoderConfig, make_text_encoder
from amplify_wm.models.forward import CODES, IMAGE_FEATURES, TEXT_EMB, ConditioningConfig
from amplify_wm.models.tokenizer import MotionTokenizer
from amplify_wm.pretrained import CheckpointError, cache_key


def check_data_fits(data: DataConfig, cond: ConditioningConfig, where: str) -> None:
    problems = []
    if data.sample_views != cond.num_views:
        problems.append(f"data.views {data.views} ({data.sample_views} per sample) vs model num_views {cond.num_views}")
    if tuple(data.image_size) != tuple(cond.image_size):
        problems.append(f"data.image_size {tuple(data.image_size)} vs model image_size {tuple(cond.image_size)}")
    if problems:
        raise CheckpointError(f"{where}: the data does not match the model: " + "; ".join(problems))


class ForwardDataset(torch.utils.data.Dataset):
    """A ``WindowDataset`` plus codes, instruction embeddings and (optionally) cached image tokens."""

    def __init__(
        self, windows: WindowDataset, codes: torch.Tensor | None, text: dict[str, torch.Tensor], features: Path | None
    ):
        self.windows, self.codes, self.text = windows, codes, text
        self.features = CachedRows(features, IMAGE_FEATURES) if features is not None else None

    def __len__(self) -> int:
        return len(self.windows)

    def __getitem__(self, i: int) -> dict:
        item = self.windows[i]
        instruction = item.pop(keys.INSTRUCTION)
        item[TEXT_EMB] = self.text[instruction]
        if self.codes is not None:
            item[CODES] = self.codes[i]
        if self.features is not None:
            item.pop(keys.IMAGES, None)
            item[IMAGE_FEATURES] = self.features[i]
        return item


def text_embeddings(text_cfg: TextEncoderConfig, instructions: list[str], cache_dir: str) -> dict[str, torch.Tensor]:
    """Embeddings of the distinct instructions, from (and into) the on-disk cache."""
    encoder = make_text_encoder(text_cfg)
    name = hashlib.sha256(encoder.signature.encode()).hexdigest()[:16]
    cache = TextEmbeddingCache(encoder, Path(cache_dir) / f"text_{name}.safetensors")
    distinct = sorted(set(instructions))
    return dict(zip(distinct, cache.get(distinct)))


@torch.no_grad()
def encode_codes(tokenizer: MotionTokenizer, batch: dict) -> torch.Tensor:
    device = next(tokenizer.parameters()).device
    images = batch.get(keys.IMAGES) if tokenizer.config.image_conditioned else None
    return tokenizer.encode(batch[keys.TRACKS].to(device), None if images is None else images.to(device))


def true_codes(tokenizer: MotionTokenizer, data: DataConfig, split: str, cache_dir: str) -> torch.Tensor:
    """(windows l) int64: the frozen tokenizer's codes of every window's true tracks, kept in memory (8
    bytes a code). Cached once per (tokenizer weights, data, split), one file for every model that reads them."""
    # How codes are decoded does not change them: the decoding is left out of the key.
    encoding = {k: v for k, v in to_dict(tokenizer.config).items() if k != "decode"}
    key = cache_key({"data": to_dict(data), "split": split, "tokenizer": encoding}, tokenizer.state_dict())
    fields = (keys.TRACKS, keys.IMAGES) if tokenizer.config.image_conditioned else (keys.TRACKS,)
    path = build_sharded_cache(
        Path(cache_dir) / f"codes_{key}.h5",
        CODES,
        WindowDataset(data, split, fields),
        lambda batch: encode_codes(tokenizer, batch),
        np.int64,
        batch_size=64,
    )
    with open_h5(path) as f:
        return torch.from_numpy(f[CODES][:])


def make_inputs(
    model, data: DataConfig, split: str, text_cfg: TextEncoderConfig, cache_dir: str, tokenizer: MotionTokenizer | None
) -> ForwardDataset:
    """The one input pipeline of both models, for training and evaluation alike.

    Caches under ``cache_dir``, each keyed by what produced it: instruction embeddings; the
    frozen tokenizer's codes; a frozen encoder's image tokens. Codes and image tokens are
    computed on the models' device, every process encoding its share (``build_sharded_cache``).
    """
    from accelerate import PartialState

    cond = model.cond.cfg
    need_images = not cond.vision_frozen or (tokenizer is not None and tokenizer.config.image_conditioned)
    fields = (keys.TRACKS, keys.VIS, keys.INSTRUCTION) + ((keys.IMAGES,) if need_images else ())
    windows = WindowDataset(data, split, fields=fields)
    with PartialState(cpu=not torch.cuda.is_available()).main_process_first():  # a few texts: one process
        text = text_embeddings(text_cfg, windows.instructions, cache_dir)
    where = {"data": to_dict(data), "split": split}
    codes = true_codes(tokenizer, data, split, cache_dir) if tokenizer is not None else None
    features = None
    if cond.vision_frozen:  # a frozen encoder gives the same tokens every epoch: compute them once
        key = cache_key({**where, "cond": to_dict(cond)}, model.cond.vision.state_dict())
        device = next(model.parameters()).device
        # Frames are read only to fill the cache; training then reads the tokens.
        features = build_sharded_cache(
            Path(cache_dir) / f"vision_{key}.h5",
            IMAGE_FEATURES,
            WindowDataset(data, split, fields=(keys.IMAGES,)),
            lambda batch: model.cond.image_tokens(batch[keys.IMAGES].to(device)),
            np.float16,
        )
    return ForwardDataset(windows, codes, text, features)
