"""``amplify-wm generate``: a motion-conditioned video from a first frame and an instruction.

Shape legend: f - generated frames per segment, h w - model frame size, H W - stored frame size.

The forward model plans motion codes from the first frame and the instruction, the video model
renders the next frames; each further segment re-plans from the last generated frame (resized
back to the forward model's input size). The loop is ``VideoPipeline.__call__``; this command
checks its inputs, calls it and writes the video.

    amplify-wm generate --checkpoint runs/video/tiny --forward runs/forward/experiments \\
                        --image first.png --prompt "open the door" --out clip.mp4 [--segments 2] [--tracks true]
"""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path
from typing import Literal

import numpy as np
import torch

from amplify_wm.errors import InputError
from amplify_wm.planning import load_rgb
from amplify_wm.training.runs import resolve_device
from video_diffusion.data import resize_uint8
from video_diffusion.model import SAMPLERS, check_eta
from video_diffusion.pipeline import VideoPipeline

log = logging.getLogger(__name__)


@dataclasses.dataclass
class GenerateConfig:
    """``amplify-wm generate --image first.png --prompt "..." --out clip.mp4``: a motion-conditioned video."""

    checkpoint: str = "runs/video/tiny"  # the video model (run folder or model dir)
    forward: str | None = "runs/forward/experiments"  # plans the motion codes (ignored by a text-only model)
    image: str = ""  # the first frame: RGB PNG/JPEG at the training data's frame size
    prompt: str = ""
    out: str = "clip.gif"  # .gif, .mp4 (OpenCV mp4v: players only) or .webm (VP8: browsers too)
    segments: int = 1  # motion windows one after another; each re-plans from the last generated frame
    sampler: Literal["ddpm", "ddim"] = "ddim"
    steps: int | None = None  # denoising steps (default: 100 for DDPM, 10 for DDIM)
    eta: float = 0.0  # DDIM's stochasticity (0 = deterministic, 1 = the posterior's variance); DDIM only
    guidance: float = 1.0  # classifier-free guidance weight (1 = the conditional model, 0 = unconditional)
    temperature: float = 0.0  # of the forward model's plan (0 = greedy, the paper's)
    top_k: int | None = None
    seed: int = 0
    tracks: bool = False  # draw each segment's predicted tracks on its first frame, beside the video
    scale: int = 2  # pixel upscaling of the written frames
    fps: float = 4.0
    cache_dir: str = "runs/cache"
    device: str = "auto"

    def __post_init__(self):
        if self.segments < 1 or self.scale < 1:
            raise ValueError(f"segments and scale must be >= 1, got {self.segments} and {self.scale}")
        if self.sampler not in SAMPLERS:
            raise ValueError(f"sampler must be one of {SAMPLERS}, got {self.sampler!r}")
        if not self.guidance >= 0:
            raise ValueError(f"guidance must be >= 0, got {self.guidance}")
        check_eta(self.sampler, self.eta)


@torch.no_grad()
def generate(cfg: GenerateConfig) -> dict:
    from amplify_wm.tracks.viz import VIDEO_SUFFIXES, draw_tracks, write_video

    # 1. Check inputs before loading anything heavy.
    if not cfg.prompt.strip():
        raise InputError("--prompt is empty: the video model is conditioned on an instruction")
    if not cfg.image:
        raise InputError("--image is required (the first frame)")
    if Path(cfg.out).suffix.lower() not in VIDEO_SUFFIXES:
        raise InputError(f"--out {cfg.out}: the video is written as one of {VIDEO_SUFFIXES}")
    # 2. The pipeline: the video model, and for motion conditioning the forward model of the same tokenizer.
    pipe = VideoPipeline.from_pretrained(
        cfg.checkpoint, forward=cfg.forward, cache_dir=cfg.cache_dir, device=resolve_device(cfg.device)
    )
    c = pipe.video.config
    image = load_rgb(cfg.image, pipe.frame_size)  # (H W 3) uint8: wrong size or channel layout -> InputError
    # 3. Plan, sample, go on from the last generated frame (one generator for plans and noise).
    out = pipe(
        image,
        cfg.prompt,
        cfg.steps,
        cfg.guidance,
        cfg.segments,
        torch.Generator().manual_seed(cfg.seed),
        cfg.sampler,
        cfg.eta,
        cfg.temperature,
        cfg.top_k,
    )
    # 4. Compose (each segment's planned tracks on its first frame, beside the video) and write atomically.
    panels = []
    if cfg.tracks:
        for k, tracks in enumerate(out.tracks):  # segment k starts from frame k f (0: the given one)
            start = image if k == 0 else resize_uint8(out.frames[k * c.future_frames], pipe.frame_size)
            panels.append(draw_tracks(start, tracks, None, image_size=pipe.frame_size, scale=1))
        if not panels:
            log.warning("--tracks: %s is a text-only model; there are no motion plans to draw", cfg.checkpoint)
    h, w = c.image_size[0] * cfg.scale, c.image_size[1] * cfg.scale
    out_frames = []
    for i, f in enumerate(out.frames):
        row = [resize_uint8(f, (h, w)) if cfg.scale > 1 else f]
        if panels:
            segment = max(0, (i - 1) // c.future_frames)  # frame 0 and segment 0's frames show plan 0
            row.append(resize_uint8(panels[segment], (h, w)))
        out_frames.append(np.concatenate(row, axis=1))
    path = write_video(np.stack(out_frames), cfg.out, fps=cfg.fps)
    return {
        "out": str(path),
        "frames": len(out_frames),
        "size": list(out_frames[0].shape[:2]),
        "prompt": cfg.prompt,
        "segments": cfg.segments,
        "codes": [p.tolist() for p in out.plans],
        "sampler": cfg.sampler,
        "eta": cfg.eta,
        "guidance": cfg.guidance,
    }
