"""Training and evaluation clips of the video branch: frames aligned with the motion window.

Shape legend: f - future frames, H W - stored frame size, h w - model frame size, l - text
tokens, e - text width, q - motion codes.

A clip is one window of ``WindowDataset`` (one camera per sample with ``view_samples``): the
window's frame t and ``future_frames`` more (``clip_frames``): with ``clip: window`` the frames at
t + ``frame_steps(horizon, future_frames)[1:]``, where steps past the episode's end repeat its
last frame, as the track files pad it; with ``clip: episode`` (AVDC's) frames spread evenly from t
to the episode's last frame. An item holds

- ``VIDEO``       (1+f 3 h w) float32 in [-1, 1]   (``prepare_frames``: the one preprocessing)
- ``TEXT_TOKENS`` (l e) float32, ``TEXT_MASK`` (l) bool   the instruction's token states, zero-padded
- ``CODES``       (q) int64   the frozen tokenizer's codes of the window's true tracks (when asked)
- ``TEXT_EMB``    (e) float32 the forward model's instruction embedding (when asked, for its plans)
- ``IMAGES``      (1 H W 3) uint8 the stored first frame (when asked: the forward model's input)
- ``PLAN_TRACKS`` (f n 2) float32 the tracks the true codes decode to at the future frames' track
  steps (``geometry: warp``; ``plan_tracks``, the decoding the pipeline applies to planned codes)

Caches under ``cache_dir``: the instruction token states (``TextTokenCache``) and the codes of the
true tracks, which is the very file ``train forward`` builds for the same data and tokenizer
(``codes_<key>.h5``; built on every process's share when missing); with the warp, the tracks those
codes decode to (``plantracks_<key>.h5``, float16, read per clip from disk).
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

import numpy as np
import torch

from amplify_wm.config import to_dict
from amplify_wm.data import keys
from amplify_wm.data.cache import build_sharded_cache
from amplify_wm.data.dataset import DataConfig, WindowDataset
from amplify_wm.data.hdf5 import open_h5
from amplify_wm.data.inputs import true_codes  # the forward stage's caches: one file for both
from amplify_wm.data.reader import DataError
from amplify_wm.models.encoders import TextEncoderConfig
from amplify_wm.models.forward import CODES, TEXT_EMB
from amplify_wm.models.tokenizer import MotionTokenizer
from amplify_wm.pretrained import cache_key  # the forward stage's cache keys: one file for both
from amplify_wm.tracks.grid import grid_points
from video_diffusion.model import PLAN_TRACKS, TEXT_MASK, TEXT_TOKENS, VIDEO, clip_frames, frame_steps, prepare_frames
from video_diffusion.text import TextTokenCache

log = logging.getLogger(__name__)


def decode_codes(tokenizer: MotionTokenizer, codes: torch.Tensor) -> torch.Tensor:
    """(b q) codes -> (b t n 2) normalised tracks of the grid seeded on the first frame (the tokenizer's decoding)."""
    n = tokenizer.config.num_points
    device = next(tokenizer.parameters()).device
    start = torch.from_numpy(grid_points(round(n**0.5)))[None, None].to(device)  # (1 1 n 2)
    return tokenizer.decode(codes.to(device), start.expand(codes.shape[0], -1, -1, -1))[:, 0]


def plan_tracks(tokenizer: MotionTokenizer, codes: torch.Tensor, horizon: int, future_frames: int) -> torch.Tensor:
    """(b q) codes -> (b f n 2) the tracks they decode to at the future frames' track steps (``PLAN_TRACKS``)."""
    return decode_codes(tokenizer, codes)[:, torch.from_numpy(frame_steps(horizon, future_frames)[1:])]


def plan_tracks_cache(
    data: DataConfig, split: str, tokenizer: MotionTokenizer, codes: torch.Tensor, cache_dir: str, future_frames: int
) -> Path:
    """HDF5 of (windows f n 2) float16: the split's true codes (``amplify_wm.data.inputs.true_codes``)
    decoded by ``plan_tracks``."""
    where = {"data": to_dict(data), "split": split, "future_frames": future_frames, "decoded": "plan_tracks"}
    key = cache_key({**where, "tokenizer": to_dict(tokenizer.config)}, tokenizer.state_dict())
    return build_sharded_cache(
        Path(cache_dir) / f"plantracks_{key}.h5",
        PLAN_TRACKS,
        torch.utils.data.StackDataset(codes=codes),
        lambda batch: plan_tracks(tokenizer, batch["codes"], data.horizon, future_frames),
        np.float16,
        batch_size=64,
    )


class PlanTracks:
    """Rows of a ``plan_tracks_cache`` file, read from disk per clip (the file opened once per process)."""

    def __init__(self, path: Path):
        self.path, self._file, self._pid = Path(path), None, None
        with open_h5(self.path) as f:
            self.shape = tuple(f[PLAN_TRACKS].shape)

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, i: int) -> torch.Tensor:
        if self._file is None or self._pid != os.getpid():  # a DataLoader worker opens its own handle
            self._file, self._pid = open_h5(self.path), os.getpid()
        return torch.from_numpy(self._file[PLAN_TRACKS][i].astype(np.float32))

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_file": None, "_pid": None}


def pad_tokens(states: torch.Tensor, length: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(l e) token states -> (length e) zero-padded and (length) bool mask."""
    if states.shape[0] > length:
        raise ValueError(f"{states.shape[0]} text tokens, more than max_text_tokens {length}")
    out = torch.zeros(length, states.shape[1], dtype=torch.float32)
    out[: states.shape[0]] = states
    return out, torch.arange(length) < states.shape[0]


class VideoClips(torch.utils.data.Dataset):
    """Clips of a split (see the module docstring); ``codes`` / ``text_emb`` add those keys."""

    def __init__(
        self,
        data: DataConfig,
        split: str,
        image_size: tuple[int, int],
        future_frames: int,
        text: dict[str, torch.Tensor],
        max_text_tokens: int,
        codes: torch.Tensor | None = None,
        text_emb: dict[str, torch.Tensor] | None = None,
        with_images: bool = False,
        clip: str = "window",
        plan_tracks: PlanTracks | None = None,
    ):
        self.windows = WindowDataset(data, split, fields=(keys.INSTRUCTION,))
        self.data, self.split, self._tracks = data, split, None
        self.image_size, self.max_text_tokens = tuple(image_size), max_text_tokens
        self.clip, self.horizon, self.future_frames = clip, data.horizon, future_frames
        self.text, self.codes, self.text_emb, self.with_images = text, codes, text_emb, with_images
        self.plan_tracks = plan_tracks
        for name, cache in (("codes", codes), ("plan tracks", plan_tracks)):
            if cache is not None and len(cache) != len(self.windows):
                raise DataError(
                    f"the {name} cache holds {len(cache)} windows, the {split} split {len(self.windows)}: "
                    "a stale cache? delete it"
                )
        index = self.windows.index
        self.lengths = np.bincount(index[index[:, 1] == 0, 0])  # frames per episode (one window per frame)

    def __len__(self) -> int:
        return len(self.windows)

    def task(self, i: int) -> str:
        return self.windows.task(i)

    def true_tracks(self, i: int) -> np.ndarray:
        """(f n 2) normalised true tracks of window clip ``i`` at its frames' track steps (``frame_steps``)."""
        if self.clip != "window":
            raise ValueError(
                "true tracks at a clip's frames exist for window clips only (clip: episode spans the "
                "whole episode, longer than one track window)"
            )
        if self._tracks is None:
            self._tracks = WindowDataset(self.data, self.split, fields=(keys.TRACKS,))
        tracks = self._tracks[i][keys.TRACKS][0].numpy()  # (h n 2) of its one camera
        return tracks[frame_steps(self.horizon, self.future_frames)]

    def raw_frames(self, i: int, start: int | None = None) -> np.ndarray:
        """(1+f H W 3) uint8 stored frames of clip ``i``, or of the clip of its episode and camera starting at
        frame ``start`` (steps past the episode's end repeat its last frame)."""
        episode, _, t = (int(x) for x in self.windows.index[i])
        t = t if start is None else start
        frames = clip_frames(self.clip, t, int(self.lengths[episode]), self.horizon, self.future_frames)
        unique, inverse = np.unique(frames, return_inverse=True)  # HDF5 reads increasing, distinct indices
        return self.windows.frames(episode, self.windows.sample_views(i)[0], unique)[inverse]

    def __getitem__(self, i: int) -> dict:
        raw = torch.from_numpy(self.raw_frames(i))
        instruction = self.windows.instructions[int(self.windows.index[i, 0])]
        tokens, mask = pad_tokens(self.text[instruction], self.max_text_tokens)
        item = {VIDEO: prepare_frames(raw, self.image_size), TEXT_TOKENS: tokens, TEXT_MASK: mask}
        if self.codes is not None:
            item[CODES] = self.codes[i]
        if self.text_emb is not None:
            item[TEXT_EMB] = self.text_emb[instruction]
        if self.plan_tracks is not None:
            item[PLAN_TRACKS] = self.plan_tracks[i]
        if self.with_images:
            item[keys.IMAGES] = raw[:1]  # (1 H W 3): the forward model's view of the first frame
        return item


def make_clips(
    data: DataConfig,
    split: str,
    model_cfg,
    text: TextTokenCache,
    cache_dir: str,
    tokenizer: MotionTokenizer | None,
    forward_text: TextEncoderConfig | None = None,
    with_images: bool = False,
) -> VideoClips:
    """The one input pipeline of training and evaluation: text tokens and codes from their caches.

    ``forward_text``: also the forward model's instruction embeddings (``TEXT_EMB``), for its plans.
    """
    from accelerate import PartialState

    from amplify_wm.data.inputs import text_embeddings

    windows = WindowDataset(data, split, fields=(keys.INSTRUCTION,))
    text_emb = None
    with PartialState(cpu=not torch.cuda.is_available()).main_process_first():  # a few texts: one process writes
        states = text.get(windows.instructions)
        if forward_text is not None:
            text_emb = text_embeddings(forward_text, windows.instructions, cache_dir)
    codes = true_codes(tokenizer, data, split, cache_dir) if tokenizer is not None else None
    plans = None
    if model_cfg.geometry == "warp":
        if tokenizer is None:
            raise ValueError("geometry warp decodes the codes to tracks: it needs the tokenizer")
        plans = PlanTracks(plan_tracks_cache(data, split, tokenizer, codes, cache_dir, model_cfg.future_frames))
    return VideoClips(
        data,
        split,
        model_cfg.image_size,
        model_cfg.future_frames,
        states,
        model_cfg.max_text_tokens,
        codes,
        text_emb,
        with_images,
        model_cfg.clip,
        plans,
    )


def resize_uint8(frame: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(H W 3) uint8 -> (h w 3) uint8: cubic when enlarging, area when shrinking (a re-planning frame's resize)."""
    import cv2

    if tuple(frame.shape[:2]) == tuple(size):
        return frame
    interp = cv2.INTER_CUBIC if size[0] > frame.shape[0] else cv2.INTER_AREA
    return cv2.resize(frame, (size[1], size[0]), interpolation=interp)
