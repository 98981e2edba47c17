"""Motion-conditioned video diffusion (paper §3.3 and appendix "Video Prediction"; AVDC, Ko et al. 2023).

Shape legend: b - batch, f - generated frames, c - channels, h w - frame size, H W - stored frame
size, l - text tokens, k - codebook size, q - motion codes, e - text width, d - conditioning
width, m - resampler latents.

1. Frames: the window's first frame and ``future_frames`` frames spread over its ``horizon``
   track steps (``frame_steps``: AVDC's 1 + 7 at the paper's 16 steps), resized to
   ``image_size`` and scaled to [-1, 1] by ``prepare_frames`` (training and inference alike).
2. Denoiser (``unet: avdc``, the default): AVDC's (2+1)-D UNet (``video_diffusion/unet.py``):
   every 3 x 3 convolution a spatial one followed by a temporal Conv1d, ``layers_per_block``
   ResNet blocks per level down (+ 1 up), spatial-only self-attention at the downsampling
   factors ``attention_factors`` and in the middle, no temporal attention, space-only
   resampling. The first frame is repeated over time and concatenated on channels to every noisy
   frame (in 6 -> out 3). ``unet: diffusers_3d`` is diffusers' ``UNet3DConditionModel`` (temporal
   attention, cross-attention at the ``attention_levels`` lowest resolutions): the branch's first
   model, kept to load its checkpoints and as an ablation.
3. Conditioning: the instruction's token states, zero-padded to ``max_text_tokens``, and the
   motion codes' embeddings (the frozen tokenizer's code vectors, as the forward model uses them),
   each projected to ``cond_dim`` and concatenated into one fixed-length sequence (paper, appendix
   "Video Prediction"), go through a Perceiver resampler: ``resampler_latents`` learned latents
   plus ``resampler_mean_latents`` made from the tokens' mean (AVDC: 64 + 4); padded tokens are
   never attended to. With ``cond_mode: pooled`` (AVDC's, the default) the latents' mean goes
   through a Linear and is added to the timestep embedding; there is no cross-attention.
   ``cross_attention`` is the ablation: the UNet attends to the latents after every
   self-attention. ``use_motion: false`` is the text-only AVDC baseline: the same model without
   the motion tokens.
4. What is diffused (``target``). ``frames`` (AVDC's): the future frames themselves, the UNet
   predicting v. ``residual`` (our switch, the CPU presets'): the future frames' difference from the
   first frame, halved to stay in [-1, 1], ``r = (frame - first) / 2``; the UNet predicts the clean
   residual (x0) and its output convolution starts at zero, so an untrained model predicts r = 0 and
   samples the first frame repeated, exactly. Training only has to add what moves. The loss is the
   same min-SNR v-loss, with v computed from the predicted x0 (``v_from_x0``): for x0 it weighs the
   squared error by min(snr, gamma).
5. Tracks as geometry (``geometry: warp``, beyond the paper, a switch beside its Perceiver path):
   the tracks the motion codes decode to (``PLAN_TRACKS``: the 20 x 20 grid's positions at the
   generated frames' track steps) become a dense displacement field, the grid points' displacements
   spread bilinearly over the frame (``warp_first``), and the first frame warped along it is given
   to the UNet as 3 more input channels per frame (in 9 -> out 3). Where the conditioning is dropped
   for classifier-free guidance, the warp is too: the unwarped first frame stands in.
6. Diffusion: 100-step cosine schedule, v-prediction, min-SNR-gamma loss weights (gamma 5);
   classifier-free guidance: with probability ``cond_drop_prob`` the resampler's latents (text
   and motion together) are replaced by a learned null context; sampling with DDPM or DDIM
   (diffusers' schedulers) mixes ``uncond + w (cond - uncond)``.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import numpy as np
import torch
import torch.nn.functional as F
from einops import rearrange, repeat
from torch import nn

from amplify_wm.config import require_positive
from amplify_wm.models.forward import CODES
from amplify_wm.pretrained import PretrainedModel
from amplify_wm.tracks.grid import grid_points
from video_diffusion.unet import AVDCUNet

VIDEO = "video"  # batch key: (b 1+f 3 h w) float32 in [-1, 1], the first frame then the future frames
TEXT_TOKENS = "text_tokens"  # batch key: (b l e) float32 instruction token states (zero-padded)
TEXT_MASK = "text_mask"  # batch key: (b l) bool, True for a real token
# batch key (geometry warp): (b f n 2) normalised (row, col) tracks of the s x s grid that the codes decode
# to, at the generated frames' track steps (``frame_steps(...)[1:]``)
PLAN_TRACKS = "plan_tracks"

SAMPLERS = ("ddpm", "ddim")
TARGETS = ("frames", "residual")
GEOMETRIES = ("none", "warp")


def clip_frames(clip: str, start: int, length: int, horizon: int, future_frames: int) -> np.ndarray:
    """(1+f) frame indices of the clip starting at ``start`` in an episode of ``length`` frames.

    ``window``: the motion window's frames, ``start + frame_steps(...)``; steps past the episode's end
    repeat its last frame, as the track files pad it. ``episode`` (AVDC's clip): 1 + f frames spread
    evenly from ``start`` to the episode's last frame.
    """
    if clip == "episode":
        return np.round(np.linspace(start, length - 1, future_frames + 1)).astype(np.int64)
    return np.minimum(start + frame_steps(horizon, future_frames), length - 1)


def frame_steps(horizon: int, future_frames: int) -> np.ndarray:
    """Track steps of the clip's frames: 0 then ``future_frames`` steps spread evenly up to ``horizon - 1``.

    AVDC's 1 + 7 frames over the paper's 16 steps: [0, 2, 4, 6, 9, 11, 13, 15].
    """
    if not 1 <= future_frames <= horizon - 1:
        raise ValueError(f"future_frames must be in [1, {horizon - 1}] for a horizon of {horizon}, got {future_frames}")
    return np.round(np.linspace(0, horizon - 1, future_frames + 1)).astype(np.int64)


def prepare_frames(frames: torch.Tensor, image_size: tuple[int, int]) -> torch.Tensor:
    """(... H W 3) uint8 RGB -> (... 3 h w) float32 in [-1, 1] at ``image_size`` (antialiased resize).

    The one preprocessing of training clips, of a user's first frame and of a re-planning frame.
    """
    if frames.dtype != torch.uint8 or frames.ndim < 3 or frames.shape[-1] != 3:
        raise ValueError(f"frames must be (... H W 3) uint8 RGB, got {frames.dtype} {tuple(frames.shape)}")
    lead = frames.shape[:-3]
    x = rearrange(frames.reshape(-1, *frames.shape[-3:]), "n H W c -> n c H W").float() / 255.0
    if tuple(x.shape[-2:]) != tuple(image_size):
        x = F.interpolate(x, size=tuple(image_size), mode="bilinear", antialias=True, align_corners=False)
    return (x * 2 - 1).reshape(*lead, 3, *image_size)


def to_uint8(video: torch.Tensor) -> np.ndarray:
    """(... 3 h w) in [-1, 1] -> (... h w 3) uint8 numpy (for writing and for the forward model)."""
    x = ((video.detach().float().clamp(-1, 1) + 1) * 127.5).round().to(torch.uint8)
    return x.movedim(-3, -1).cpu().numpy()


def warp_first(first: torch.Tensor, tracks: torch.Tensor) -> torch.Tensor:
    """(b 3 h w) first frames + (b f n 2) tracks of the s x s grid -> (b 3 f h w) the first frame moved along them.

    The grid points' displacements from their start (``grid_points``: the centres of an s x s tiling
    of the frame) are spread bilinearly over every pixel, and pixel q takes the first frame at
    q - d(q) (a backward warp, exact for a uniform shift; borders repeat the edge).
    """
    if tracks.ndim != 4 or tracks.shape[-1] != 2 or round(tracks.shape[2] ** 0.5) ** 2 != tracks.shape[2]:
        raise ValueError(f"tracks must be (b f n 2) on a square grid of n points, got {tuple(tracks.shape)}")
    b, f, n, _ = tracks.shape
    s, (h, w) = round(n**0.5), first.shape[-2:]
    start = torch.from_numpy(grid_points(s)).to(device=first.device, dtype=torch.float32)  # (n 2)
    d = rearrange(tracks.float() - start, "b f (r c) k -> (b f) k r c", r=s)
    d = F.interpolate(d, size=(h, w), mode="bilinear", align_corners=False)  # (bf 2 h w): (row, col) per pixel
    rows = torch.linspace(-1 + 1 / h, 1 - 1 / h, h, device=first.device)  # pixel centres (align_corners False)
    cols = torch.linspace(-1 + 1 / w, 1 - 1 / w, w, device=first.device)
    base = torch.stack(torch.meshgrid(rows, cols, indexing="ij"), dim=-1)  # (h w 2) (row, col)
    source = (base - rearrange(d, "n k h w -> n h w k")).flip(-1)  # grid_sample takes (x, y) = (col, row)
    image = repeat(first.float(), "b c h w -> (b f) c h w", f=f)
    out = F.grid_sample(image, source, mode="bilinear", padding_mode="border", align_corners=False)
    return rearrange(out, "(b f) c h w -> b c f h w", b=b).to(first.dtype)


@dataclasses.dataclass
class VideoDiffusionConfig:
    """AVDC-style video diffusion; defaults are AVDC's Meta-World model (128 px, 1 + 7 frames, 128 channels)."""

    image_size: tuple[int, int] = (128, 128)  # (h, w) of the generated frames (AVDC Meta-World: 128 x 128)
    future_frames: int = 7  # frames generated after the first one (AVDC: 7)
    horizon: int = 16  # track steps the frames are spread over (the tokenizer's window, paper: 16)
    # window: the frames of the motion window (16 steps); episode: AVDC's clip, 1 + f frames from the
    # start frame to the episode's last frame (conditioned on the codes of the window at the start).
    clip: Literal["window", "episode"] = "window"
    # frames: diffuse the future frames (AVDC's); residual: diffuse their difference from the first
    # frame, the UNet predicting it with a zero-initialised output, so an untrained model copies the
    # first frame (the CPU presets'; module docstring, step 4).
    target: Literal["frames", "residual"] = "frames"
    # none: the paper's conditioning; warp: also the first frame warped along the tracks the codes decode
    # to, as 3 more input channels per frame (module docstring, step 5; needs use_motion)
    geometry: Literal["none", "warp"] = "none"
    # UNet.
    unet: Literal["avdc", "diffusers_3d"] = "avdc"  # avdc = AVDC's UNet (video_diffusion/unet.py)
    channels: int = 128  # base width (AVDC Meta-World: 128)
    channel_mults: list[int] = dataclasses.field(default_factory=lambda: [1, 2, 3, 4, 5])  # AVDC: 1-5
    # ResNet blocks per level going down (up: one more). AVDC: 2. At AVDC's size the avdc UNet has
    # 193.4M parameters with the conditioning Linear, exactly AVDC's (docs/RESULTS.md, "The `avdc` preset
    # against AVDC's own model").
    layers_per_block: int = 2
    attention_factors: list[int] = dataclasses.field(default_factory=lambda: [8, 16])  # avdc: self-attention
    # at these downsampling factors (AVDC: 8 and 16 = the 16 x 16 and 8 x 8 maps at 128 px) and in the middle
    attention_head_dim: int = 32  # avdc: channels per attention head (AVDC: 32)
    attention_levels: int = 1  # diffusers_3d: cross-attention blocks at the lowest N resolutions (0 = mid only)
    attention_heads: int = 8  # diffusers_3d: heads
    norm_groups: int = 32  # GroupNorm groups; must divide every width (small for tiny CPU models)
    # Conditioning.
    use_motion: bool = True  # false = text only: the AVDC baseline
    cond_mode: Literal["cross_attention", "pooled"] = "pooled"  # pooled = AVDC's: added to the timestep embedding
    cond_dim: int = 512  # width of the projected tokens and the resampler (AVDC: 512)
    resampler_latents: int = 64  # learned latents (AVDC: 64)
    resampler_mean_latents: int = 4  # latents made from the tokens' mean (AVDC: 4)
    resampler_depth: int = 2  # AVDC: 2
    resampler_heads: int = 8
    text_dim: int = 384  # the text encoder's width (MiniLM 384, T5-small 512; set from the encoder)
    max_text_tokens: int = 32  # the text encoder's max_length
    codebook_size: int = 1920  # of the tokenizer (set from it)
    code_length: int = 15  # motion codes per window (set from the tokenizer)
    code_dim: int = 768  # width of the tokenizer's code vectors (set from it)
    tokenizer_path: str = ""  # the tokenizer whose codes condition this model ...
    tokenizer_fingerprint: str = ""  # ... and its fingerprint, checked against the forward model's
    # Diffusion (AVDC: 100-step cosine schedule, v-prediction, min-SNR gamma 5, p = 0.1 CFG dropout).
    train_timesteps: int = 100
    min_snr_gamma: float | None = 5.0  # None = plain MSE on v
    cond_drop_prob: float = 0.1

    def __post_init__(self):
        require_positive(
            self,
            "future_frames",
            "channels",
            "layers_per_block",
            "attention_heads",
            "norm_groups",
            "cond_dim",
            "resampler_latents",
            "resampler_depth",
            "resampler_heads",
            "text_dim",
            "max_text_tokens",
            "codebook_size",
            "code_length",
            "code_dim",
            "train_timesteps",
        )
        frame_steps(self.horizon, self.future_frames)  # validates future_frames against horizon
        self._check_unet()
        self._check_conditioning()
        if self.clip not in ("window", "episode"):
            raise ValueError(f"clip must be 'window' or 'episode', got {self.clip!r}")
        if self.target not in TARGETS:
            raise ValueError(f"target must be one of {TARGETS}, got {self.target!r}")
        if self.geometry not in GEOMETRIES:
            raise ValueError(f"geometry must be one of {GEOMETRIES}, got {self.geometry!r}")
        if self.geometry == "warp" and not self.use_motion:
            raise ValueError(
                "geometry warp warps the first frame along the tracks the motion codes decode to: "
                "it needs use_motion true"
            )
        if self.geometry == "warp" and self.clip != "window":
            raise ValueError(
                "geometry warp needs clip window: the decoded tracks cover one motion window, not an episode-long clip"
            )

    def _check_unet(self) -> None:
        """The image size, the UNet's widths and levels, its attention."""
        if len(self.image_size) != 2 or min(self.image_size) < 8:
            raise ValueError(f"image_size must be (h, w) of at least 8 px, got {self.image_size}")
        if not self.channel_mults or min(self.channel_mults) < 1:
            raise ValueError(f"channel_mults must be a non-empty list of positive integers, got {self.channel_mults}")
        down = 2 ** (len(self.channel_mults) - 1)
        if self.image_size[0] % down or self.image_size[1] % down:
            raise ValueError(
                f"image_size {tuple(self.image_size)} must be divisible by {down} "
                f"({len(self.channel_mults)} levels halve it {len(self.channel_mults) - 1} times)"
            )
        bad = [self.channels * m for m in self.channel_mults if (self.channels * m) % self.norm_groups]
        if bad:
            raise ValueError(f"norm_groups {self.norm_groups} must divide every UNet width; it does not divide {bad}")
        if self.unet not in ("avdc", "diffusers_3d"):
            raise ValueError(f"unet must be 'avdc' or 'diffusers_3d', got {self.unet!r}")
        factors = [2**i for i in range(len(self.channel_mults))]
        if self.unet == "avdc" and any(f not in factors for f in self.attention_factors):
            raise ValueError(
                f"attention_factors must be downsampling factors of this UNet {factors}, got {self.attention_factors}"
            )
        if self.unet == "avdc" and (
            self.attention_head_dim < 1 or any(w % self.attention_head_dim for w in self.widths)
        ):
            raise ValueError(f"attention_head_dim {self.attention_head_dim} must divide every UNet width {self.widths}")
        if not 0 <= self.attention_levels <= len(self.channel_mults):
            raise ValueError(f"attention_levels must be in [0, {len(self.channel_mults)}], got {self.attention_levels}")

    def _check_conditioning(self) -> None:
        """The resampler, the conditioning mode, classifier-free guidance's drop and the loss weight."""
        if self.resampler_mean_latents < 0:
            raise ValueError(f"resampler_mean_latents must be >= 0, got {self.resampler_mean_latents}")
        if self.cond_mode not in ("cross_attention", "pooled"):
            raise ValueError(f"cond_mode must be 'cross_attention' or 'pooled', got {self.cond_mode!r}")
        if self.cond_dim % self.resampler_heads:
            raise ValueError(
                f"cond_dim ({self.cond_dim}) must be divisible by resampler_heads ({self.resampler_heads})"
            )
        if not 0.0 <= self.cond_drop_prob < 1.0:
            raise ValueError(f"cond_drop_prob must be in [0, 1), got {self.cond_drop_prob}")
        if self.min_snr_gamma is not None and not self.min_snr_gamma > 0:
            raise ValueError(f"min_snr_gamma must be > 0 or null, got {self.min_snr_gamma}")

    @property
    def widths(self) -> list[int]:
        return [self.channels * m for m in self.channel_mults]

    @property
    def in_channels(self) -> int:
        """The UNet's input: the noisy frames, the first frame and, with the warp, the warped first frame."""
        return 9 if self.geometry == "warp" else 6


# ---------------------------------------------------------------------- conditioning
class PerceiverResampler(nn.Module):
    """Flamingo's Perceiver resampler: ``latents`` learned queries attend to [tokens ; latents], ``depth`` times.

    Any number of input tokens; padded ones (``mask`` False) are never attended to.
    """

    def __init__(
        self, dim: int, latents: int = 64, depth: int = 2, heads: int = 8, ff_mult: int = 4, mean_latents: int = 0
    ):
        super().__init__()
        self.latents = nn.Parameter(torch.randn(latents, dim) * 0.02)
        # AVDC (imagen-pytorch's resampler): ``mean_latents`` more latents made from the tokens' mean.
        self.mean_latents = mean_latents
        self.from_mean = nn.Sequential(nn.LayerNorm(dim), nn.Linear(dim, mean_latents * dim)) if mean_latents else None
        self.layers = nn.ModuleList(
            nn.ModuleDict(
                {
                    "norm_tokens": nn.LayerNorm(dim),
                    "norm_latents": nn.LayerNorm(dim),
                    "attn": nn.MultiheadAttention(dim, heads, batch_first=True),
                    "ff": nn.Sequential(
                        nn.LayerNorm(dim), nn.Linear(dim, ff_mult * dim), nn.GELU(), nn.Linear(ff_mult * dim, dim)
                    ),
                }
            )
            for _ in range(depth)
        )
        self.norm = nn.LayerNorm(dim)

    def forward(self, tokens: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
        """(b n d) tokens, (b n) bool mask (True = real) -> (b m d) latents, m = mean_latents + latents."""
        if tokens.ndim != 3 or tokens.shape[-1] != self.latents.shape[-1]:
            raise ValueError(f"resampler tokens must be (b n {self.latents.shape[-1]}), got {tuple(tokens.shape)}")
        b, m = tokens.shape[0], self.latents.shape[0]
        mask = torch.ones(tokens.shape[:2], dtype=torch.bool, device=tokens.device) if mask is None else mask
        if mask.shape != tokens.shape[:2] or not mask.any(1).all():
            raise ValueError(
                f"resampler mask must be (b n) bool with a real token in every row, got {tuple(mask.shape)}"
            )
        x = self.latents.expand(b, -1, -1)
        if self.from_mean is not None:  # the mean over real tokens only
            keep = mask[..., None].to(tokens.dtype)
            mean = (tokens * keep).sum(1) / keep.sum(1)  # (b d)
            extra = rearrange(self.from_mean(mean), "b (m d) -> b m d", m=self.mean_latents)
            x = torch.cat([extra, x], dim=1)
            m += self.mean_latents
        ignore = torch.cat([~mask, torch.zeros(b, m, dtype=torch.bool, device=mask.device)], dim=1)  # (b n+m)
        for layer in self.layers:
            q = layer["norm_latents"](x)
            kv = torch.cat([layer["norm_tokens"](tokens), q], dim=1)  # latents also attend to themselves
            x = x + layer["attn"](q, kv, kv, key_padding_mask=ignore, need_weights=False)[0]
            x = x + layer["ff"](x)
        return self.norm(x)


# ---------------------------------------------------------------------- the model
def make_scheduler(cfg: VideoDiffusionConfig, sampler: str = "ddpm"):
    """diffusers' DDPM or DDIM scheduler on AVDC's schedule: cosine betas, v-prediction, x0 clipped to [-1, 1]."""
    from diffusers import DDIMScheduler, DDPMScheduler

    if sampler not in SAMPLERS:
        raise ValueError(f"sampler must be one of {SAMPLERS}, got {sampler!r}")
    common = dict(
        num_train_timesteps=cfg.train_timesteps,
        beta_schedule="squaredcos_cap_v2",
        prediction_type="v_prediction",
        clip_sample=True,
        clip_sample_range=1.0,
    )
    if sampler == "ddpm":
        return DDPMScheduler(**common)
    # "trailing": few-step DDIM starts at the last training step (pure noise), not at T - T/k.
    return DDIMScheduler(**common, timestep_spacing="trailing", set_alpha_to_one=True)


def check_eta(sampler: str, eta: float) -> None:
    """DDIM's eta is in [0, 1]; DDPM has none (its variance is the posterior's)."""
    if not 0.0 <= eta <= 1.0:
        raise ValueError(f"eta must be in [0, 1], got {eta}")
    if eta and sampler != "ddim":
        raise ValueError(f"eta is DDIM's; the {sampler} sampler takes none (got eta {eta})")


def x0_from_v(scheduler, x_t: torch.Tensor, v: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """The clean sample from a v-prediction: x0 = sqrt(abar_t) x_t - sqrt(1 - abar_t) v (per-sample t)."""
    abar = scheduler.alphas_cumprod.to(x_t.device, torch.float64)[t.to(x_t.device)]
    shape = (-1,) + (1,) * (x_t.ndim - 1)
    a, s = abar.sqrt().view(shape), (1 - abar).sqrt().view(shape)
    return (a * x_t.double() - s * v.double()).to(x_t.dtype)


def v_from_x0(scheduler, x_t: torch.Tensor, x0: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """The v of a clean-sample prediction: v = (sqrt(abar_t) x_t - x0) / sqrt(1 - abar_t) (``x0_from_v``'s inverse)."""
    abar = scheduler.alphas_cumprod.to(x_t.device, torch.float64)[t.to(x_t.device)]
    shape = (-1,) + (1,) * (x_t.ndim - 1)
    a, s = abar.sqrt().view(shape), (1 - abar).sqrt().view(shape)
    return ((a * x_t.double() - x0.double()) / s).to(x_t.dtype)


class VideoDiffusion(PretrainedModel):
    """First frame + instruction (+ motion codes) -> the next ``future_frames`` frames."""

    model_type = "video_diffusion"
    config_class = VideoDiffusionConfig

    def __init__(self, config: VideoDiffusionConfig):
        super().__init__(config)
        c = config
        # 1. Conditioning tokens -> resampler latents (and the learned null context for CFG).
        self.text_in = nn.Linear(c.text_dim, c.cond_dim)
        self.text_pos = nn.Parameter(torch.randn(c.max_text_tokens, c.cond_dim) * 0.02)
        if c.use_motion:
            # The frozen tokenizer's code vectors (``MotionTokenizer.code_table()``), saved with the model.
            self.register_buffer("code_table", torch.zeros(c.codebook_size, c.code_dim))
            self.motion_in = nn.Linear(c.code_dim, c.cond_dim)
            self.motion_pos = nn.Parameter(torch.randn(c.code_length, c.cond_dim) * 0.02)
        self.resampler = PerceiverResampler(
            c.cond_dim, c.resampler_latents, c.resampler_depth, c.resampler_heads, mean_latents=c.resampler_mean_latents
        )
        latents = c.resampler_latents + c.resampler_mean_latents
        self.null_context = nn.Parameter(torch.randn(latents, c.cond_dim) * 0.02)
        # 2. The (2+1)-D UNet.
        if c.unet == "avdc":
            self.unet = AVDCUNet(
                c.in_channels,
                3,
                c.channels,
                c.channel_mults,
                c.layers_per_block,
                c.attention_factors,
                c.attention_head_dim,
                c.norm_groups,
                c.cond_dim,
                c.cond_mode,
            )
        else:
            self.unet = self._diffusers_unet()
        if c.target == "residual":  # the UNet's x0 starts at 0: the untrained model copies the first frame
            out = self.unet.conv_out
            spatial = out.spatial if c.unet == "avdc" else out  # avdc: a Conv2d, then a Temporal with zero bias
            nn.init.zeros_(spatial.weight)
            nn.init.zeros_(spatial.bias)
        self.scheduler = make_scheduler(c, "ddpm")  # the training schedule (not a module: nothing to save)

    def _diffusers_unet(self) -> nn.Module:
        """diffusers' UNet3DConditionModel, cross-attention blocks at the lowest ``attention_levels`` resolutions."""
        from diffusers import UNet3DConditionModel

        c = self.config
        levels = len(c.channel_mults)
        attn = [i >= levels - c.attention_levels for i in range(levels)]
        return UNet3DConditionModel(
            sample_size=c.image_size[0],
            in_channels=c.in_channels,
            out_channels=3,
            down_block_types=tuple("CrossAttnDownBlock3D" if a else "DownBlock3D" for a in attn),
            up_block_types=tuple("CrossAttnUpBlock3D" if a else "UpBlock3D" for a in reversed(attn)),
            block_out_channels=tuple(c.widths),
            layers_per_block=c.layers_per_block,
            norm_num_groups=c.norm_groups,
            cross_attention_dim=c.cond_dim,
            attention_head_dim=c.attention_heads,  # diffusers: this is the head count
            time_cond_proj_dim=c.cond_dim if c.cond_mode == "pooled" else None,
        )

    @classmethod
    def upgrade_config(cls, config: dict) -> dict:
        """A checkpoint whose config has no ``unet`` field is diffusers' UNet3D without mean-pooled latents
        (the only video model before the avdc UNet)."""
        if "unet" not in config:
            config = {**config, "unet": "diffusers_3d", "resampler_mean_latents": 0}
        return config

    # ------------------------------------------------------------------ checks
    def set_code_table(self, table: torch.Tensor) -> None:
        """Fill the motion-code vectors from the tokenizer (``MotionTokenizer.code_table()``, (k d))."""
        c = self.config
        if not c.use_motion:
            raise ValueError("this is a text-only video model (use_motion false): it has no motion codes")
        if tuple(table.shape) != (c.codebook_size, c.code_dim):
            raise ValueError(f"code table has shape {tuple(table.shape)}, expected ({c.codebook_size}, {c.code_dim})")
        self.code_table.copy_(table.detach())

    def check_video(self, video: torch.Tensor) -> None:
        c = self.config
        want = (c.future_frames + 1, 3, *c.image_size)
        if video.ndim != 5 or tuple(video.shape[1:]) != want:
            raise ValueError(
                f"'{VIDEO}' has shape {tuple(video.shape)}, expected (b, {', '.join(map(str, want))}) = "
                "(b 1+f 3 h w) in [-1, 1]"
            )

    def check_first(self, first: torch.Tensor) -> None:
        want = (3, *self.config.image_size)
        if first.ndim != 4 or tuple(first.shape[1:]) != want:
            raise ValueError(f"first frames have shape {tuple(first.shape)}, expected (b, {', '.join(map(str, want))})")

    # ------------------------------------------------------------------ conditioning
    def context(self, batch: dict) -> torch.Tensor:
        """Text tokens (+ motion codes) of a batch -> (b m d) resampler latents."""
        c = self.config
        text, mask = batch[TEXT_TOKENS], batch[TEXT_MASK]  # (b l e), (b l)
        if text.ndim != 3 or text.shape[-1] != c.text_dim or text.shape[1] > c.max_text_tokens:
            raise ValueError(
                f"'{TEXT_TOKENS}' must be (b, <= {c.max_text_tokens}, {c.text_dim}), got {tuple(text.shape)}"
                " - from another text encoder?"
            )
        pad = c.max_text_tokens - text.shape[1]  # one fixed-length sequence (paper, appendix "Video Prediction")
        text, mask = F.pad(text, (0, 0, 0, pad)), F.pad(mask.bool(), (0, pad), value=False)
        tokens = [self.text_in(text.to(self.text_in.weight.dtype)) + self.text_pos]
        masks = [mask]
        if c.use_motion:
            codes = batch.get(CODES)
            if codes is None or codes.ndim != 2 or codes.shape[1] != c.code_length or codes.dtype != torch.int64:
                got = None if codes is None else f"{codes.dtype} {tuple(codes.shape)}"
                raise ValueError(f"'{CODES}' must be int64 (b, {c.code_length}) motion codes, got {got}")
            if codes.min() < 0 or codes.max() >= c.codebook_size:
                raise ValueError(
                    f"codes must be in [0, {c.codebook_size}), got [{int(codes.min())}, {int(codes.max())}]"
                    " - from another tokenizer?"
                )
            tokens.append(self.motion_in(F.embedding(codes, self.code_table)) + self.motion_pos)  # (b q d)
            masks.append(torch.ones_like(codes, dtype=torch.bool))
        return self.resampler(torch.cat(tokens, dim=1), torch.cat(masks, dim=1))

    def warped(self, batch: dict, first: torch.Tensor) -> torch.Tensor | None:
        """``geometry: warp``: (b 3 f h w) the first frame warped along the batch's ``PLAN_TRACKS``; else None."""
        c = self.config
        if c.geometry != "warp":
            return None
        tracks = batch.get(PLAN_TRACKS)
        if tracks is None or tracks.ndim != 4 or tracks.shape[:2] != (first.shape[0], c.future_frames):
            got = None if tracks is None else tuple(tracks.shape)
            raise ValueError(
                f"geometry warp needs '{PLAN_TRACKS}': (b, {c.future_frames}, n, 2) tracks the codes "
                f"decode to at the generated frames' steps, got {got}"
            )
        if not torch.isfinite(tracks).all():
            raise ValueError(f"'{PLAN_TRACKS}' holds NaN or inf")
        return warp_first(first, tracks.to(first.device))

    def denoise(
        self,
        x_t: torch.Tensor,
        t: torch.Tensor,
        first: torch.Tensor,
        context: torch.Tensor,
        warped: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """(b 3 f h w) noisy target, (b) steps, (b 3 h w) first frame, (b m d) context -> (b 3 f h w) v.

        ``warped``: (b 3 f h w) the warped first frame (``geometry: warp``; None there: the unwarped
        first frame, as for the null context). With ``target: residual`` the UNet's output is the
        clean residual, turned into v here, so the loss, guidance and schedulers see v whatever the target.
        """
        still = repeat(first, "b c h w -> b c f h w", f=x_t.shape[2])
        parts = [x_t, still]
        if self.config.geometry == "warp":
            parts.append(still if warped is None else warped.to(x_t.dtype))
        inp = torch.cat(parts, dim=1)  # (b 6 f h w), with the warp (b 9 f h w)
        if self.config.unet == "avdc":
            out = self.unet(inp, t, context)
        elif self.config.cond_mode == "pooled":  # AVDC: the pooled context is added to the timestep embedding
            pooled = context.mean(dim=1)  # (b d)
            out = self.unet(inp, t, encoder_hidden_states=pooled[:, None], timestep_cond=pooled).sample
        else:
            out = self.unet(inp, t, encoder_hidden_states=context).sample
        if self.config.target == "residual":
            return v_from_x0(self.scheduler, x_t, out.to(x_t.dtype), t)
        return out

    def to_target(self, future: torch.Tensor, first: torch.Tensor) -> torch.Tensor:
        """(b 3 f h w) future frames, (b 3 h w) first frame in [-1, 1] -> (b 3 f h w) what is diffused."""
        if self.config.target == "residual":
            return (future - first[:, :, None]) / 2
        return future

    def from_target(self, x: torch.Tensor, first: torch.Tensor) -> torch.Tensor:
        """``to_target``'s inverse: (b 3 f h w) diffused sample -> (b 3 f h w) frames in [-1, 1]."""
        if self.config.target == "residual":
            x = first[:, :, None] + 2 * x
        return x.clamp(-1, 1)

    # ------------------------------------------------------------------ training
    def forward(self, batch: dict) -> tuple[torch.Tensor, dict]:
        from diffusers.training_utils import compute_snr

        c = self.config
        video = batch[VIDEO]  # (b 1+f 3 h w)
        self.check_video(video)
        first = video[:, 0]  # (b 3 h w)
        x0 = self.to_target(rearrange(video[:, 1:], "b f c h w -> b c f h w"), first)
        b = x0.shape[0]
        # 1. Conditioning, dropped (text and motion together) with p = cond_drop_prob for CFG.
        context = self.context(batch)
        warped = self.warped(batch, first)
        if self.training and c.cond_drop_prob > 0:
            drop = torch.rand(b, device=x0.device) < c.cond_drop_prob
            context = torch.where(drop[:, None, None], self.null_context.to(context.dtype), context)
            if warped is not None:  # the null condition has no motion: the unwarped first frame
                still = repeat(first, "b c h w -> b c f h w", f=warped.shape[2])
                warped = torch.where(drop[:, None, None, None, None], still, warped)
        # 2. Noise at a random step; the v target.
        t = torch.randint(0, c.train_timesteps, (b,), device=x0.device)
        noise = torch.randn_like(x0)
        x_t = self.scheduler.add_noise(x0, noise, t)
        target = self.scheduler.get_velocity(x0, noise, t)
        # 3. Min-SNR-gamma weights for v-prediction: min(snr, gamma) / (snr + 1) (Hang et al. 2023).
        pred = self.denoise(x_t, t, first, context, warped)
        per = (pred.float() - target.float()).pow(2).mean(dim=(1, 2, 3, 4))  # (b)
        if c.min_snr_gamma is not None:
            snr = compute_snr(self.scheduler, t)
            per = per * snr.clamp(max=c.min_snr_gamma) / (snr + 1)
        loss = per.mean()
        metrics = {"v_mse": (pred.float() - target.float()).pow(2).mean().detach()}
        if not self.training:  # a one-step estimate of the frames, in pixel terms ([0, 1])
            x0_hat = x0_from_v(self.scheduler, x_t.float(), pred.float(), t).clamp(-1, 1)
            frames_hat, frames = self.from_target(x0_hat, first.float()), self.from_target(x0.float(), first.float())
            metrics["x0_mse"] = ((frames_hat - frames) / 2).pow(2).mean().detach()
        return loss, metrics

    # ------------------------------------------------------------------ sampling
    def guided(
        self,
        x_t: torch.Tensor,
        t: torch.Tensor,
        first: torch.Tensor,
        context: torch.Tensor,
        guidance: float,
        warped: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Classifier-free guidance: uncond + w (cond - uncond); w = 1 is the conditional pass, w = 0 the unconditional.

        The unconditional pass has the null context and, with the warp, the unwarped first frame.
        """
        null = self.null_context.to(context.dtype).expand_as(context)
        if guidance == 1.0:
            return self.denoise(x_t, t, first, context, warped)
        if guidance == 0.0:
            return self.denoise(x_t, t, first, null)
        if warped is not None:
            warped = torch.cat([warped, repeat(first, "b c h w -> b c f h w", f=warped.shape[2])])
        both = self.denoise(
            torch.cat([x_t, x_t]), torch.cat([t, t]), torch.cat([first, first]), torch.cat([context, null]), warped
        )
        cond, uncond = both.chunk(2)
        return uncond + guidance * (cond - uncond)

    @torch.no_grad()
    def sample(
        self,
        batch: dict,
        first: torch.Tensor,
        sampler: str = "ddpm",
        steps: int | None = None,
        guidance: float = 1.0,
        generator: torch.Generator | None = None,
        eta: float = 0.0,
    ) -> torch.Tensor:
        """(b 3 h w) first frames in [-1, 1] + conditioning -> (b f 3 h w) generated frames in [-1, 1].

        The scheduler denoises what the model diffuses (``target``); frames are made from it at the end.

        ``steps``: denoising steps (default: all ``train_timesteps`` for DDPM, 10 for DDIM).
        ``eta``: DDIM's stochasticity (0 deterministic, 1 the DDPM posterior's variance at DDIM's
        steps; diffusers' ``eta``); DDIM only.
        ``generator``: a CPU generator; the initial noise (and DDPM's) comes from it, so equal
        seeds give equal noise whatever the conditioning.
        """
        c = self.config
        # 1. Check inputs.
        self.check_first(first)
        if not guidance >= 0:
            raise ValueError(f"guidance must be >= 0, got {guidance}")
        check_eta(sampler, eta)
        steps = steps or (c.train_timesteps if sampler == "ddpm" else 10)
        if not 1 <= steps <= c.train_timesteps:
            raise ValueError(f"steps must be in [1, {c.train_timesteps}], got {steps}")
        # 2. Conditioning.
        context = self.context(batch)
        warped = self.warped(batch, first)
        # 3. Scheduler.
        scheduler = make_scheduler(c, sampler)
        scheduler.set_timesteps(steps, device=first.device)
        # 4. Initial noise (drawn on the CPU generator: reproducible across devices).
        shape = (first.shape[0], 3, c.future_frames, *c.image_size)
        x = torch.randn(shape, generator=generator, dtype=torch.float32).to(first.device) * scheduler.init_noise_sigma
        # 5. Denoising loop.
        extra = {"eta": eta} if sampler == "ddim" else {}  # DDPMScheduler.step takes no eta
        for t in scheduler.timesteps:
            tt = torch.full((first.shape[0],), int(t), device=first.device, dtype=torch.int64)
            v = self.guided(x, tt, first, context, guidance, warped)
            x = scheduler.step(v.float(), t, x, generator=generator, **extra).prev_sample
        return rearrange(self.from_target(x, first), "b c f h w -> b f c h w")
