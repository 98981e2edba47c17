"""Planning: from an image and an instruction to motion, with a trained forward model and its tokenizer.

Shape legend: l - codes, e - text embedding width, t - track frames, n - points.

``plan_tracks`` is one view's plan: the forward model's codes, decoded by the tokenizer from the
query grid into tracks. ``load_rgb`` reads the image a plan starts from, at the model's size.
The policy's and the video pipeline's plans go through ``plan_tracks``' two halves the same way
(``ForwardModel.generate``, then ``MotionTokenizer.decode``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from amplify_wm.data import keys
from amplify_wm.errors import InputError, InputNotFound
from amplify_wm.models.forward import TEXT_EMB, ForwardModel
from amplify_wm.models.tokenizer import MotionTokenizer


def load_rgb(path: str, image_size: tuple[int, int]) -> np.ndarray:
    """An RGB image file as (H W 3) uint8, refusing other sizes and non-RGB files."""
    from PIL import Image

    p = Path(path)
    if not p.is_file():
        raise InputNotFound(f"image not found: {p}")
    with Image.open(p) as im:
        if im.mode != "RGB":
            raise InputError(
                f"{p} is a {im.mode} image; expected 3-channel RGB (convert it first, e.g. PIL's .convert('RGB'))"
            )
        arr = np.array(im)  # a writable copy
    if tuple(arr.shape[:2]) != tuple(image_size):
        raise InputError(
            f"{p} is {arr.shape[0]}x{arr.shape[1]} (H x W); the model takes {image_size[0]}x"
            f"{image_size[1]}: resize it the way the training frames were made"
        )
    return arr


@torch.no_grad()
def plan_tracks(
    model: ForwardModel,
    tokenizer: MotionTokenizer,
    image: np.ndarray,
    text: torch.Tensor,
    temperature: float = 0.0,
    top_k: int | None = None,
    generator: torch.Generator | None = None,
) -> tuple[torch.Tensor, np.ndarray]:
    """One view's motion plan: the forward model's codes (l) for ``image`` (H W 3) uint8 and the
    instruction embedding ``text`` (e), and the tokenizer's decoding of them from the query grid,
    tracks (t n 2) normalised (row, col). Greedy at temperature 0 (the paper's setting)."""
    from amplify_wm.tracks.grid import grid_points

    device = next(model.parameters()).device
    batch = {keys.IMAGES: torch.from_numpy(image)[None, None].to(device), TEXT_EMB: text[None].to(device)}
    codes = model.generate(batch, temperature=temperature, top_k=top_k, generator=generator)  # (1 l)
    n = tokenizer.config.num_points
    start = torch.from_numpy(grid_points(int(round(n**0.5))))[None, None].to(device)  # (1 1 n 2)
    tracks = tokenizer.decode(codes, start)[0, 0].cpu().numpy()  # (t n 2)
    return codes[0], tracks
