"""Inverse dynamics (paper §2.4, appendix "Inverse Dynamics"): image, proprio, motion codes -> action chunk.

Shape legend: b - batch, v - views, H W - image size, p - image tokens (all views), d - proprio
dim, l - motion codes, m - memory tokens (p + 1 + l), k - chunk steps, a - action dim,
h - hidden width, c - code-vector width.

1. Memory: the image tokens of every view (the conditioning encoders of the forward model:
   a ResNet-18 feature map or the compact CNN, linearly projected, learned positions), one
   proprio token (normalised proprio, linear) and - unless behaviour cloning (``use_codes``
   false) - one token per motion code: the frozen tokenizer's code vector (a buffer filled from
   ``MotionTokenizer.code_table()``, as the forward model's ``code_inputs tokenizer``), linearly
   projected, plus a learned position per code.
2. Decoder: ``chunk_size`` learned action queries (one per chunk step), ``layers`` blocks of
   self-attention -> MLP -> cross-attention to the memory -> MLP (``amplify_wm.models.layers.Block``).
3. Head, on each query's output:
   - ``gaussian`` (the paper's): tanh mean, a normal truncated to the action support [-1, 1],
     std fixed (0.1) or learned; loss = NLL discounted by gamma^k over the chunk steps
     (paper Eq. "inv_dynamics", gamma = 0.99). Inference takes the mean.
   - ``diffusion`` (ablation): a 1-D convolutional denoiser over the chunk, conditioned on the
     query outputs, trained with a diffusers ``DDPMScheduler`` (epsilon prediction), sampled with
     DDPM or DDIM.
   - ``flow`` (ablation): flow matching on the straight (optimal-transport) path from noise to
     actions, the same denoiser predicting the velocity, 10 midpoint-ODE steps at inference.
   The diffusion and flow losses are per-step MSEs with the same discount and mask.

Loss normalisation: the discounted per-step losses are averaged with weights gamma^k * mask
(``sum_k w_k L_k / sum_k w_k`` over the batch): the paper's sum over steps up to a constant
factor (sum_k 0.99^k = 14.9 for 16 steps), and a sample with a short valid chunk counts per
valid step, not more.

Normalisation, inside the model, so callers pass raw proprio and get raw actions (statistics
of the training split, saved as buffers with the weights):
- proprio: mean / std per dimension (a constant dimension, std < 1e-6, is only centred);
- actions: ``action_norm none`` (default) uses them as stored - Meta-World's and LIBERO's
  action spaces are [-1, 1] already, and the truncated Gaussian and the samplers live on
  [-1, 1]; the stage checks the training actions lie there. ``minmax`` maps each dimension's
  training min / max to [-1, 1] for robots with other units. Targets are clamped to [-1, 1]
  (held-out actions may exceed the training range); predictions come back inside it.

Padding past an episode's end (``pad_mode``): ``mask`` drops those steps from the loss (their
weight is 0); ``zero`` is the reference's: the zero actions the dataset pads with are targets.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import torch
import torch.nn.functional as F
from einops import rearrange, repeat
from torch import nn

from amplify_wm.config import require_positive
from amplify_wm.data import keys
from amplify_wm.models.encoders import ConvTokens, ResNet18Tokens, check_images, random_shift
from amplify_wm.models.forward import CODES, IMAGE_FEATURES, ConditioningConfig
from amplify_wm.models.layers import Block
from amplify_wm.pretrained import PretrainedModel

HEADS = ("gaussian", "diffusion", "flow")
LOG_STD_RANGE = (math.log(1e-3), math.log(2.0))  # learned std bounds: keeps the NLL finite
CONSTANT_STD = 1e-6  # a proprio dimension with a smaller std is constant: centred only
ACTION_RANGE_TOL = 1e-3  # `action_norm none`: raw training actions must lie in [-1 - tol, 1 + tol]


@dataclasses.dataclass
class VisionConfig:
    """The image encoder, with the forward model's switches (``ConditioningConfig`` minus the text).

    Validated by ``ConditioningConfig`` itself, so the two accept exactly the same settings.
    """

    num_views: int = 1
    image_size: tuple[int, int] = (128, 128)
    vision_weights: Literal["imagenet", "timm", "none"] = "imagenet"  # paper: ImageNet ResNet-18
    vision_weights_path: str | None = None
    vision_input: Literal["auto", "imagenet", "unit"] = "auto"
    vision_frozen: bool = True
    vision_input_size: int = 224
    vision_tokens: Literal["patch", "pooled"] = "patch"
    vision_arch: Literal["resnet18", "cnn"] = "resnet18"
    vision_width: int = 128
    vision_lr_scale: float = 1.0
    augment_shift: int = 0  # DrQ random shift in pixels while training (needs a trained encoder)

    def __post_init__(self):
        ConditioningConfig(**dataclasses.asdict(self))  # the forward model's validation, one rule set


@dataclasses.dataclass
class InverseConfig:
    """Inverse dynamics model (paper Table "Hyperparameters": 4 layers, 8 heads, hidden 768, 57M).

    The paper's 57M leaves out the frozen image encoder: ours is 57.8M without the ResNet-18, 69.0M
    with it (2 views, LIBERO's 9-d proprio and 7-d actions; ``benchmarks/param_counts.py``).
    """

    vision: VisionConfig = dataclasses.field(default_factory=VisionConfig)
    proprio_dim: int = 4  # set from the data by the stage (Meta-World: hand xyz + gripper)
    action_dim: int = 4  # set from the data by the stage (Meta-World: xyz delta + gripper)
    chunk_size: int = 16  # actions per prediction, one query each (paper: 16 = the track horizon)
    hidden: int = 768
    layers: int = 4
    heads: int = 8
    dropout: float = 0.1
    # false = behaviour cloning: the same model without motion codes (the paper's "inverse only").
    use_codes: bool = True
    codebook_size: int = 1920  # of the tokenizer (set from it)
    code_length: int = 15  # codes per window (set from the tokenizer)
    code_dim: int = 768  # width of the tokenizer's code vectors (set from it)
    # The tokenizer whose codes this model reads, and the forward model whose plans it was
    # fine-tuned on ("" = none): a policy bundle checks its stages against these.
    tokenizer_path: str = ""
    tokenizer_fingerprint: str = ""
    forward_path: str = ""
    forward_fingerprint: str = ""
    head: Literal["gaussian", "diffusion", "flow"] = "gaussian"  # paper: gaussian (others: ablations)
    gamma: float = 0.99  # discount of the per-step loss over the chunk (paper: 0.99)
    pad_mode: Literal["mask", "zero"] = "mask"  # steps past the episode's end: masked out, or zero targets
    action_norm: Literal["none", "minmax"] = "none"
    std: float = 0.1  # Gaussian std (reference: 0.1), or the initial one when learned
    learn_std: bool = False
    denoiser_width: int = 256  # channels of the diffusion / flow denoiser
    denoiser_blocks: int = 3
    diffusion_train_steps: int = 100
    diffusion_sampler: Literal["ddpm", "ddim"] = "ddim"
    diffusion_sample_steps: int = 10  # DDIM steps (DDPM always runs all diffusion_train_steps)
    flow_steps: int = 10  # midpoint-ODE steps (paper: 10)

    def __post_init__(self):
        require_positive(
            self,
            "proprio_dim",
            "action_dim",
            "chunk_size",
            "hidden",
            "layers",
            "heads",
            "codebook_size",
            "code_length",
            "code_dim",
            "denoiser_width",
            "denoiser_blocks",
            "diffusion_train_steps",
            "diffusion_sample_steps",
            "flow_steps",
        )
        if self.hidden % self.heads:
            raise ValueError(f"hidden ({self.hidden}) must be divisible by heads ({self.heads})")
        for name, allowed in (
            ("head", HEADS),
            ("pad_mode", ("mask", "zero")),
            ("action_norm", ("none", "minmax")),
            ("diffusion_sampler", ("ddpm", "ddim")),
        ):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {list(allowed)}, got {getattr(self, name)!r}")
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"gamma must be in (0, 1], got {self.gamma}")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"dropout must be in [0, 1), got {self.dropout}")
        lo, hi = (math.exp(x) for x in LOG_STD_RANGE)
        if not lo <= self.std <= hi:
            raise ValueError(f"std must be in [{lo:g}, {hi:g}], got {self.std}")
        if self.diffusion_sample_steps > self.diffusion_train_steps:
            raise ValueError(
                f"diffusion_sample_steps ({self.diffusion_sample_steps}) cannot exceed "
                f"diffusion_train_steps ({self.diffusion_train_steps})"
            )


# ---------------------------------------------------------------------- the truncated normal
def truncated_normal_log_prob(
    x: torch.Tensor, mean: torch.Tensor, std: torch.Tensor, low: float = -1.0, high: float = 1.0
) -> torch.Tensor:
    """log density of N(mean, std^2) truncated to [low, high], at x in [low, high] (elementwise).

    log p(x) = log phi((x - mean) / std) - log std - log(Phi(beta) - Phi(alpha)), with
    alpha = (low - mean) / std and beta = (high - mean) / std. The normaliser is computed from
    log Phi (``torch.special.log_ndtr``) so it stays finite when the mass sits in a tail:
    log(Phi(beta) - Phi(alpha)) = log Phi(beta) + log(1 - exp(log Phi(alpha) - log Phi(beta))),
    mirrored (Phi(-alpha) - Phi(-beta)) when the interval lies above the mean.
    """
    z = (x - mean) / std
    alpha, beta = (low - mean) / std, (high - mean) / std
    upper = alpha > 0  # the whole interval above the mean: use the mirrored, left-tail form
    a, b = torch.where(upper, -beta, alpha), torch.where(upper, -alpha, beta)  # a < b, b <= 0 or straddling
    log_b, log_a = torch.special.log_ndtr(b), torch.special.log_ndtr(a)
    log_z = log_b + torch.log1p(-torch.exp(log_a - log_b))
    return -0.5 * z**2 - 0.5 * math.log(2 * math.pi) - torch.log(std) - log_z


def discount_weights(chunk: int, gamma: float, device=None) -> torch.Tensor:
    """(k) gamma^k for k = 0 .. chunk-1: the weight of each chunk step's loss (paper: gamma = 0.99)."""
    return gamma ** torch.arange(chunk, dtype=torch.float32, device=device)


def weighted_step_mean(per_step: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """(b k) per-step losses, (b k) weights -> sum(w L) / sum(w); 0 (with a gradient) if all weights are 0."""
    total = weights.sum()
    return (per_step * weights).sum() / total.clamp(min=1e-12)


# ---------------------------------------------------------------------- heads
class GaussianHead(nn.Module):
    """tanh mean and a fixed or learned std of a normal truncated to [-1, 1] per action dimension."""

    def __init__(self, cfg: InverseConfig):
        super().__init__()
        self.mean = nn.Linear(cfg.hidden, cfg.action_dim)
        self.learn_std = cfg.learn_std
        if cfg.learn_std:
            self.log_std = nn.Linear(cfg.hidden, cfg.action_dim)
            nn.init.zeros_(self.log_std.weight)
            nn.init.constant_(self.log_std.bias, math.log(cfg.std))
        else:
            self.register_buffer("fixed_std", torch.tensor(cfg.std), persistent=False)

    def distribution(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(b k h) -> mean (b k a) in (-1, 1) and std (b k a)."""
        mean = torch.tanh(self.mean(features))
        if self.learn_std:
            std = self.log_std(features).clamp(*LOG_STD_RANGE).exp()
        else:
            std = self.fixed_std.expand_as(mean)
        return mean, std

    def step_loss(self, features: torch.Tensor, target: torch.Tensor, generator=None) -> tuple[torch.Tensor, dict]:
        """(b k h), (b k a) normalised targets -> (b k) NLL per step (summed over action dims)."""
        mean, std = self.distribution(features.float())
        nll = -truncated_normal_log_prob(target, mean, std).sum(-1)
        return nll, {"_mean": mean.detach()}

    def sample(self, features: torch.Tensor, generator=None) -> torch.Tensor:
        """The mean: deterministic actions (b k a) in (-1, 1)."""
        return self.distribution(features.float())[0]


class ChunkDenoiser(nn.Module):
    """1-D convolutional denoiser over the chunk: (noisy actions, query outputs, time) -> (b k a).

    Input channels per step: the noisy action, the step's query output (projected) and a
    sinusoidal embedding of the timestep (diffusers' ``get_timestep_embedding``); residual blocks
    of GroupNorm -> Mish -> Conv1d(kernel 3) mix neighbouring steps.
    """

    def __init__(self, action_dim: int, cond_dim: int, width: int, blocks: int):
        super().__init__()
        self.time_dim = width
        self.time_mlp = nn.Sequential(nn.Linear(width, width), nn.Mish(), nn.Linear(width, width))
        self.cond_proj = nn.Linear(cond_dim, width)
        self.inp = nn.Conv1d(action_dim + 2 * width, width, 3, padding=1)
        self.blocks = nn.ModuleList(
            nn.Sequential(
                nn.GroupNorm(8, width),
                nn.Mish(),
                nn.Conv1d(width, width, 3, padding=1),
                nn.GroupNorm(8, width),
                nn.Mish(),
                nn.Conv1d(width, width, 3, padding=1),
            )
            for _ in range(blocks)
        )
        self.out = nn.Sequential(nn.GroupNorm(8, width), nn.Mish(), nn.Conv1d(width, action_dim, 3, padding=1))
        nn.init.zeros_(self.out[-1].weight)  # starts by predicting 0
        nn.init.zeros_(self.out[-1].bias)

    def forward(self, noisy: torch.Tensor, cond: torch.Tensor, timestep: torch.Tensor) -> torch.Tensor:
        """(b k a) noisy actions, (b k h) query outputs, (b) timesteps (float, 0..1000) -> (b k a)."""
        from diffusers.models.embeddings import get_timestep_embedding

        k = noisy.shape[1]
        temb = self.time_mlp(get_timestep_embedding(timestep, self.time_dim).to(noisy.dtype))  # (b w)
        x = torch.cat([noisy, self.cond_proj(cond), repeat(temb, "b w -> b k w", k=k)], dim=-1)
        x = self.inp(rearrange(x, "b k c -> b c k"))
        for block in self.blocks:
            x = x + block(x)
        return rearrange(self.out(x), "b a k -> b k a")


class DiffusionHead(nn.Module):
    """DDPM on normalised action chunks (epsilon prediction, squared-cosine schedule), DDPM/DDIM sampling."""

    def __init__(self, cfg: InverseConfig):
        super().__init__()
        from diffusers import DDIMScheduler, DDPMScheduler

        self.cfg = cfg
        self.denoiser = ChunkDenoiser(cfg.action_dim, cfg.hidden, cfg.denoiser_width, cfg.denoiser_blocks)
        sched = {
            "num_train_timesteps": cfg.diffusion_train_steps,
            "beta_schedule": "squaredcos_cap_v2",
            "prediction_type": "epsilon",
            "clip_sample": True,
            "clip_sample_range": 1.0,
        }
        self.train_scheduler = DDPMScheduler(**sched)
        self.sampler = DDIMScheduler(**sched) if cfg.diffusion_sampler == "ddim" else DDPMScheduler(**sched)

    def step_loss(self, features: torch.Tensor, target: torch.Tensor, generator=None) -> tuple[torch.Tensor, dict]:
        """(b k) MSE of the predicted noise per step (mean over action dims)."""
        b = target.shape[0]
        noise = torch.randn(target.shape, generator=generator, device=target.device)
        t = torch.randint(0, self.cfg.diffusion_train_steps, (b,), generator=generator, device=target.device)
        noisy = self.train_scheduler.add_noise(target, noise, t)
        pred = self.denoiser(noisy, features.float(), t.float())
        return (pred - noise).pow(2).mean(-1), {}

    def sample(self, features: torch.Tensor, generator=None) -> torch.Tensor:
        """Denoise from Gaussian noise: (b k a) in [-1, 1]."""
        cfg = self.cfg
        b, k = features.shape[:2]
        # 1. Timesteps: every DDPM step, or a DDIM subset.
        steps = cfg.diffusion_sample_steps if cfg.diffusion_sampler == "ddim" else cfg.diffusion_train_steps
        self.sampler.set_timesteps(steps, device=features.device)
        # 2. Pure noise, then the denoising loop.
        x = torch.randn((b, k, cfg.action_dim), generator=generator, device=features.device)
        for t in self.sampler.timesteps:
            eps = self.denoiser(x, features.float(), t.float().expand(b))
            x = self.sampler.step(eps, t, x, generator=generator).prev_sample
        return x.clamp(-1, 1)


class FlowHead(nn.Module):
    """Flow matching on x_s = (1 - s) noise + s action (the optimal-transport path), midpoint ODE sampling."""

    TIME_SCALE = 1000.0  # s in [0, 1] is embedded like a diffusion timestep

    def __init__(self, cfg: InverseConfig):
        super().__init__()
        self.cfg = cfg
        self.denoiser = ChunkDenoiser(cfg.action_dim, cfg.hidden, cfg.denoiser_width, cfg.denoiser_blocks)

    def velocity(self, x: torch.Tensor, features: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        return self.denoiser(x, features, s * self.TIME_SCALE)

    def step_loss(self, features: torch.Tensor, target: torch.Tensor, generator=None) -> tuple[torch.Tensor, dict]:
        """(b k) MSE of the predicted velocity (action - noise) per step."""
        b = target.shape[0]
        noise = torch.randn(target.shape, generator=generator, device=target.device)
        s = torch.rand((b,), generator=generator, device=target.device)
        x = (1 - s[:, None, None]) * noise + s[:, None, None] * target
        pred = self.velocity(x, features.float(), s)
        return (pred - (target - noise)).pow(2).mean(-1), {}

    def sample(self, features: torch.Tensor, generator=None) -> torch.Tensor:
        """``flow_steps`` midpoint steps from noise (s = 0) to actions (s = 1): (b k a) in [-1, 1]."""
        b, k = features.shape[:2]
        features = features.float()
        x = torch.randn((b, k, self.cfg.action_dim), generator=generator, device=features.device)
        h = 1.0 / self.cfg.flow_steps
        for i in range(self.cfg.flow_steps):
            s = torch.full((b,), i * h, device=features.device)
            mid = x + 0.5 * h * self.velocity(x, features, s)
            x = x + h * self.velocity(mid, features, s + 0.5 * h)
        return x.clamp(-1, 1)


HEAD_CLASSES = {"gaussian": GaussianHead, "diffusion": DiffusionHead, "flow": FlowHead}


# ---------------------------------------------------------------------- the model
def make_vision(cfg: VisionConfig) -> nn.Module:
    """The forward model's image encoders, by the same switches."""
    if cfg.vision_arch == "cnn":
        return ConvTokens(cfg.image_size, cfg.vision_width, pooled=cfg.vision_tokens == "pooled")
    return ResNet18Tokens(
        cfg.vision_weights,
        frozen=cfg.vision_frozen,
        input_size=cfg.vision_input_size,
        pooled=cfg.vision_tokens == "pooled",
        input_convention=cfg.vision_input,
        weights_path=cfg.vision_weights_path,
    )


class InverseDynamics(PretrainedModel):
    """f_inv(o_t, q_t, z_t) -> a_t:t+k. ``forward(batch) -> (loss, metrics)``; ``predict(batch)`` -> raw actions."""

    model_type = "inverse"
    config_class = InverseConfig

    def __init__(self, config: InverseConfig):
        super().__init__(config)
        c = config
        # 1. Memory tokens: images, proprio, codes.
        self.vision = make_vision(c.vision)
        self.num_image_tokens = c.vision.num_views * self.vision.num_tokens
        self.img_in = nn.Linear(self.vision.out_dim, c.hidden)
        self.img_pos = nn.Parameter(torch.randn(self.num_image_tokens, c.hidden) * 0.02)
        self.proprio_in = nn.Linear(c.proprio_dim, c.hidden)
        self.proprio_pos = nn.Parameter(torch.randn(1, c.hidden) * 0.02)
        if c.use_codes:  # the frozen tokenizer's code vectors: a buffer, saved, never trained
            self.register_buffer("code_table", torch.zeros(c.codebook_size, c.code_dim))
            self.code_proj = nn.Linear(c.code_dim, c.hidden)
            self.code_pos = nn.Parameter(torch.randn(c.code_length, c.hidden) * 0.02)
        self.memory_norm = nn.LayerNorm(c.hidden)
        # 2. Decoder: learned action queries cross-attending to the memory.
        self.queries = nn.Parameter(torch.randn(c.chunk_size, c.hidden) * 0.02)
        self.blocks = nn.ModuleList(Block(c.hidden, c.heads, c.dropout, cross=True) for _ in range(c.layers))
        self.norm = nn.LayerNorm(c.hidden)
        # 3. Action head.
        self.head = HEAD_CLASSES[c.head](c)
        # Normalisation statistics (identity until ``set_normalization``), saved with the weights.
        self.register_buffer("proprio_mean", torch.zeros(c.proprio_dim))
        self.register_buffer("proprio_std", torch.ones(c.proprio_dim))
        self.register_buffer("action_low", -torch.ones(c.action_dim))
        self.register_buffer("action_high", torch.ones(c.action_dim))
        self.register_buffer("weights", discount_weights(c.chunk_size, c.gamma), persistent=False)

    # ------------------------------------------------------------------ identity
    @property
    def chunk_size(self) -> int:
        return self.config.chunk_size

    @property
    def action_dim(self) -> int:
        return self.config.action_dim

    @property
    def proprio_dim(self) -> int:
        return self.config.proprio_dim

    @property
    def use_codes(self) -> bool:
        return self.config.use_codes

    @property
    def tokenizer_fingerprint(self) -> str:
        """Fingerprint of the tokenizer whose codes this model reads ("" for behaviour cloning)."""
        return self.config.tokenizer_fingerprint

    def lr_scales(self) -> dict[str, float]:
        """Learning-rate multipliers by parameter-name prefix (read by the trainer's optimizer)."""
        s = self.config.vision.vision_lr_scale
        return {"vision.": s} if s != 1.0 else {}

    # ------------------------------------------------------------------ set-up from the other stages
    def set_code_table(self, table: torch.Tensor) -> None:
        """Fill the code-vector table from the tokenizer (``MotionTokenizer.code_table()``, (k c))."""
        c = self.config
        if not c.use_codes:
            raise ValueError("a behaviour-cloning model (use_codes false) has no code table")
        if tuple(table.shape) != (c.codebook_size, c.code_dim):
            raise ValueError(f"code table has shape {tuple(table.shape)}, expected ({c.codebook_size}, {c.code_dim})")
        self.code_table.copy_(table.detach())

    def set_normalization(
        self, proprio_mean: torch.Tensor, proprio_std: torch.Tensor, action_low: torch.Tensor, action_high: torch.Tensor
    ) -> None:
        """Statistics of the training split: (d) proprio mean / std, (a) action min / max."""
        c = self.config
        for name, value, dim in (
            ("proprio_mean", proprio_mean, c.proprio_dim),
            ("proprio_std", proprio_std, c.proprio_dim),
            ("action_low", action_low, c.action_dim),
            ("action_high", action_high, c.action_dim),
        ):
            value = torch.as_tensor(value, dtype=torch.float32)
            if tuple(value.shape) != (dim,) or not torch.isfinite(value).all():
                raise ValueError(f"{name} must be ({dim},) finite values, got {tuple(value.shape)}")
            getattr(self, name).copy_(value)
        if (self.proprio_std <= 0).any() or (self.action_high < self.action_low).any():
            raise ValueError("proprio_std must be > 0 and action_high >= action_low")

    def normalize_proprio(self, proprio: torch.Tensor) -> torch.Tensor:
        """(b d) raw -> standardised; a constant dimension is only centred."""
        std = torch.where(self.proprio_std < CONSTANT_STD, torch.ones_like(self.proprio_std), self.proprio_std)
        return (proprio.float() - self.proprio_mean) / std

    def _action_affine(self) -> tuple[torch.Tensor, torch.Tensor]:
        """(a) centre and half-range of the action bounds."""
        return (self.action_high + self.action_low) / 2, (self.action_high - self.action_low) / 2

    def normalize_actions(self, actions: torch.Tensor) -> torch.Tensor:
        """(b k a) raw -> [-1, 1] (clamped: the support of every head); a constant dimension -> 0."""
        centre, half = self._action_affine()
        half = torch.where(half < CONSTANT_STD, torch.ones_like(half), half)
        return ((actions.float() - centre) / half).clamp(-1, 1)

    def denormalize_actions(self, actions: torch.Tensor) -> torch.Tensor:
        """(b k a) in [-1, 1] -> raw units (a constant dimension -> its one training value)."""
        centre, half = self._action_affine()
        return actions * half + centre

    # ------------------------------------------------------------------ the network
    def image_tokens(self, images: torch.Tensor) -> torch.Tensor:
        """(b v H W 3) uint8 -> (b p c) encoder tokens (what a frozen-encoder cache stores)."""
        check_images(images, self.config.vision.image_size, self.config.vision.num_views)
        return self.vision(images, self.config.vision.num_views)

    def check_codes(self, codes: torch.Tensor, b: int) -> None:
        c = self.config
        if codes.ndim != 2 or tuple(codes.shape) != (b, c.code_length) or codes.dtype != torch.int64:
            raise ValueError(
                f"'{CODES}' have {codes.dtype} {tuple(codes.shape)}, expected int64 ({b}, {c.code_length})"
            )
        if codes.min() < 0 or codes.max() >= c.codebook_size:
            raise ValueError(
                f"codes must be in [0, {c.codebook_size}), got [{int(codes.min())}, {int(codes.max())}]"
                " - from another tokenizer?"
            )

    def _memory(self, batch: dict) -> torch.Tensor:
        """Image, proprio and code tokens of a batch: (b m h)."""
        c = self.config
        # 1. Image tokens (from frames, or a frozen encoder's cached tokens).
        feats = batch.get(IMAGE_FEATURES)
        if feats is None:
            images = batch.get(keys.IMAGES)
            if images is None:
                raise ValueError(f"the batch needs '{keys.IMAGES}' (b v H W 3) uint8 or cached '{IMAGE_FEATURES}'")
            if self.training and c.vision.augment_shift:
                check_images(images, c.vision.image_size, c.vision.num_views)
                images = random_shift(images, c.vision.augment_shift)
            feats = self.image_tokens(images)
        elif tuple(feats.shape[1:]) != (self.num_image_tokens, self.vision.out_dim):
            raise ValueError(
                f"{IMAGE_FEATURES} have shape {tuple(feats.shape)}, expected "
                f"(b, {self.num_image_tokens}, {self.vision.out_dim})"
            )
        b = feats.shape[0]
        parts = [self.img_in(feats.to(self.img_in.weight.dtype)) + self.img_pos]  # (b p h)
        # 2. One proprio token.
        proprio = batch.get(keys.PROPRIO)
        if proprio is None or proprio.ndim != 2 or tuple(proprio.shape) != (b, c.proprio_dim):
            got = None if proprio is None else tuple(proprio.shape)
            raise ValueError(f"'{keys.PROPRIO}' must be (b, {c.proprio_dim}) raw proprio, got {got}")
        if not torch.isfinite(proprio).all():
            raise ValueError(f"'{keys.PROPRIO}' holds NaN/inf values")
        parts.append((self.proprio_in(self.normalize_proprio(proprio)) + self.proprio_pos)[:, None])  # (b 1 h)
        # 3. The motion codes (none for behaviour cloning).
        codes = batch.get(CODES)
        if c.use_codes:
            if codes is None:
                raise ValueError(f"this model reads motion codes: the batch needs '{CODES}' (b, {c.code_length}) int64")
            self.check_codes(codes, b)
            parts.append(self.code_proj(F.embedding(codes, self.code_table)) + self.code_pos)  # (b l h)
        elif codes is not None:
            raise ValueError(
                f"a behaviour-cloning model (use_codes false) takes no '{CODES}'; drop them from the batch"
            )
        return self.memory_norm(torch.cat(parts, dim=1))

    def features(self, batch: dict) -> torch.Tensor:
        """(b k h): the decoder's output at each action query."""
        memory = self._memory(batch)
        x = repeat(self.queries, "k h -> b k h", b=memory.shape[0])
        for block in self.blocks:
            x = block(x, memory=memory)
        return self.norm(x)

    # ------------------------------------------------------------------ training
    def step_weights(self, mask: torch.Tensor | None, b: int) -> torch.Tensor:
        """(b k) loss weight of every chunk step: gamma^k, times the mask unless ``pad_mode`` is zero."""
        w = self.weights.expand(b, -1)
        if self.config.pad_mode == "mask":
            if mask is None:
                raise ValueError(f"pad_mode mask needs '{keys.ACTION_MASK}' (b, {self.chunk_size}) bool in the batch")
            w = w * mask.to(w.dtype)
        return w

    def forward(self, batch: dict, generator: torch.Generator | None = None) -> tuple[torch.Tensor, dict]:
        c = self.config
        actions = batch.get(keys.ACTIONS)
        if actions is None or actions.ndim != 3 or tuple(actions.shape[1:]) != (c.chunk_size, c.action_dim):
            got = None if actions is None else tuple(actions.shape)
            raise ValueError(f"'{keys.ACTIONS}' must be (b, {c.chunk_size}, {c.action_dim}) raw actions, got {got}")
        mask = batch.get(keys.ACTION_MASK)
        if mask is not None and tuple(mask.shape) != tuple(actions.shape[:2]):
            raise ValueError(f"'{keys.ACTION_MASK}' has shape {tuple(mask.shape)}, expected {tuple(actions.shape[:2])}")
        target = self.normalize_actions(actions)  # (b k a) in [-1, 1]
        weights = self.step_weights(mask, actions.shape[0])  # (b k)
        per_step, extra = self.head.step_loss(self.features(batch), target, generator)  # (b k)
        loss = weighted_step_mean(per_step, weights)
        metrics = {}
        if "_mean" in extra:  # the Gaussian's prediction: its error in normalised units, on the valid steps
            valid = weights > 0
            err = (extra["_mean"] - target).pow(2).mean(-1)  # (b k)
            metrics["action_mse"] = ((err * valid).sum() / valid.sum().clamp(min=1)).detach()
        return loss, metrics

    # ------------------------------------------------------------------ inference
    @torch.no_grad()
    def predict(self, batch: dict, generator: torch.Generator | None = None) -> torch.Tensor:
        """Raw-unit action chunks (b, chunk_size, action_dim).

        ``batch``: ``"images"`` (b, v, H, W, 3) uint8 (the dataset's layout; or cached
        ``"image_features"``), ``"proprio"`` (b, d) raw, ``"codes"`` (b, code_length) int64 (omitted
        or None for behaviour cloning). The Gaussian head returns its mean (deterministic); the
        diffusion and flow heads sample with ``generator``.
        """
        batch = {k: v for k, v in batch.items() if not (k == CODES and v is None)}
        was_training = self.training
        self.eval()
        try:
            return self.denormalize_actions(self.head.sample(self.features(batch), generator))
        finally:
            self.train(was_training)
