"""Observation encoders: images -> ResNet-18 feature-map tokens.

Shape legend: b - batch, v - views, H W - image size, p - patch tokens per view (7 x 7 = 49 at
224 px input), c - channels.

The paper (§2.3) flattens the 7 x 7 feature map of an ImageNet ResNet-18 into 49 tokens per
image; the reference resizes its 128 px frames to 224 px first. Pretrained weights come from the
local torch hub cache only: nothing is downloaded at run time. When weights are asked for and
absent the error says which file to put where; there is no silent random initialisation.
"""

from __future__ import annotations

import contextlib
import contextvars
from pathlib import Path
from typing import Literal

import torch
import torch.nn.functional as F
from einops import rearrange
from torch import nn

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
RESNET18_FILE = "resnet18-f37072fd.pth"  # torchvision's ResNet18_Weights.IMAGENET1K_V1
RESNET18_URL = f"https://download.pytorch.org/models/{RESNET18_FILE}"

# Set while a checkpoint is being loaded: its weights replace any pretrained initialisation, so
# constructing the model must not need (or read) the pretrained files.
_LOADING_CHECKPOINT = contextvars.ContextVar("amplify_wm_loading_checkpoint", default=False)


class WeightsUnavailable(FileNotFoundError):
    """Pretrained weights were asked for but are not on this machine."""


@contextlib.contextmanager
def loading_checkpoint():
    token = _LOADING_CHECKPOINT.set(True)
    try:
        yield
    finally:
        _LOADING_CHECKPOINT.reset(token)


def resnet18_weights_path() -> Path:
    return Path(torch.hub.get_dir()) / "checkpoints" / RESNET18_FILE


def check_images(images: torch.Tensor, image_size: tuple[int, int], num_views: int) -> None:
    """Assert the one image layout every stage uses: (b v H W 3) uint8 RGB, channel last."""
    if not isinstance(images, torch.Tensor):
        raise TypeError(f"images must be a torch tensor, got {type(images).__name__}")
    shape = tuple(images.shape)
    want = f"(b, {num_views}, {image_size[0]}, {image_size[1]}, 3) uint8 RGB"
    if images.ndim != 5:
        raise ValueError(f"images have shape {shape}, expected {want}")
    if images.shape[-1] != 3:
        hint = " (channels first? frames are stored channel-last)" if images.shape[2] == 3 else ""
        raise ValueError(f"images have shape {shape}, expected {want}{hint}")
    if images.dtype != torch.uint8:
        raise ValueError(f"images are {images.dtype}, expected uint8 in [0, 255] ({want})")
    if images.shape[1] != num_views or tuple(images.shape[2:4]) != tuple(image_size):
        raise ValueError(f"images have shape {shape}, expected {want}")


def preprocess_images(images: torch.Tensor, input_size: int) -> torch.Tensor:
    """(b v H W 3) uint8 -> ((b v) 3 S S) float, resized and ImageNet-normalised (train = inference)."""
    x = rearrange(images, "b v h w c -> (b v) c h w").float() / 255.0
    if x.shape[-2:] != (input_size, input_size):
        x = F.interpolate(x, size=(input_size, input_size), mode="bilinear", align_corners=False, antialias=True)
    mean = x.new_tensor(IMAGENET_MEAN)[:, None, None]
    std = x.new_tensor(IMAGENET_STD)[:, None, None]
    return (x - mean) / std


class ResNet18Tokens(nn.Module):
    """ResNet-18 trunk (no pooling, no classifier) -> patch tokens (b, v*p, 512) or pooled (b, v, 512)."""

    out_dim = 512

    def __init__(self, weights: Literal["imagenet", "none"] = "imagenet", frozen: bool = True,
                 input_size: int = 224, pooled: bool = False):  # fmt: skip
        super().__init__()
        from torchvision.models import resnet18  # torchvision is the `vision` extra

        if weights not in ("imagenet", "none"):
            raise ValueError(f"vision weights must be 'imagenet' or 'none', got {weights!r}")
        net = resnet18(weights=None)
        if weights == "imagenet" and not _LOADING_CHECKPOINT.get():
            path = resnet18_weights_path()
            if not path.is_file():
                raise WeightsUnavailable(
                    f"ResNet-18 ImageNet weights not found at {path}. Put {RESNET18_FILE} there "
                    f"(from {RESNET18_URL}, e.g. on a machine with internet: python -c \"import torchvision; "
                    "torchvision.models.resnet18(weights='IMAGENET1K_V1')\" and copy the file), or set "
                    "the vision weights to 'none' to train the encoder from scratch"
                )
            net.load_state_dict(torch.load(path, map_location="cpu", weights_only=True))
        self.trunk = nn.Sequential(*list(net.children())[:-2])  # drop avgpool and fc
        self.input_size = input_size
        self.pooled = pooled
        self.frozen = frozen
        if frozen:
            self.trunk.requires_grad_(False)
        self.num_tokens = 1 if pooled else (input_size // 32) ** 2

    def train(self, mode: bool = True):
        super().train(mode)
        if self.frozen:
            self.trunk.eval()  # a frozen encoder keeps its ImageNet batch-norm statistics
        return self

    def forward(self, images: torch.Tensor, num_views: int) -> torch.Tensor:
        x = preprocess_images(images, self.input_size)  # ((b v) 3 S S)
        with torch.set_grad_enabled(torch.is_grad_enabled() and not self.frozen):
            fmap = self.trunk(x)  # ((b v) 512 s s)
        if self.pooled:
            return rearrange(fmap.mean(dim=(2, 3)), "(b v) c -> b v c", v=num_views)
        return rearrange(fmap, "(b v) c h w -> b (v h w) c", v=num_views)
