"""AVDC's (2+1)-D video UNet (Ko et al. 2023, `flowdiffusion/unet.py` UnetMW over guided-diffusion's
UNetModel with ``dims=3``), composed from diffusers' blocks where they fit.

Shape legend: b - batch, c - channels, f - frames, h w - feature map size, d - conditioning width,
m - conditioning tokens (resampler latents), e - timestep-embedding width.

What makes it AVDC's and not diffusers' ``UNet3DConditionModel``:
1. Every 3 x 3 convolution is a per-frame spatial convolution followed by a dense Conv1d over time
   (kernel 3, zero-padded, initialised to the identity); 1 x 1 skip convolutions have no temporal
   part. diffusers' ``TemporalConvLayer`` is a four-layer residual stack placed after a whole
   ResNet block instead, so the ResNet block is written here (diffusers' ``ResnetBlock2D`` has no
   place for a temporal convolution after each of its convolutions). On a CPU neither folds frames
   into the batch (``as_3d``): the spatial one runs as a 1 x 3 x 3 Conv3d on the (b c f h w) tensor,
   the temporal one as a 3 x 1 Conv2d on its (b c f (h w)) view, with the same weights.
2. Self-attention is spatial only (per frame) and sits at the levels whose downsampling factor is
   in ``attention_factors`` (AVDC: 8 and 16) and in the middle block. There is no temporal
   attention: frames mix only through the temporal convolutions.
3. ``res_blocks`` ResNet blocks per level going down and ``res_blocks + 1`` going up (AVDC: 2 / 3);
   time is never down- or upsampled.
4. The timestep embedding (sinusoid of width ``channels``, cos first, then Linear-SiLU-Linear to
   4 x ``channels``) is added inside every ResNet block (no scale-shift). With ``pooled``
   conditioning the mean of the resampler's latents goes through a Linear and is **added to the
   timestep embedding**: AVDC's only conditioning path. ``cross_attention`` (our ablation) leaves
   the embedding alone and adds a cross-attention layer to the latents after every self-attention.

diffusers supplies the timestep sinusoid and MLP (``Timesteps``, ``TimestepEmbedding``), the
attention layers (``Attention``: GroupNorm, q/k/v with bias, residual, SDPA) and the spatial
down/upsampling convolutions (``Downsample2D``, ``Upsample2D``).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from einops import rearrange
from torch import nn

COND_MODES = ("pooled", "cross_attention")


def as_3d(x: torch.Tensor) -> bool:
    """Whether the (2+1)-D convolutions run on the (b c f h w) tensor itself, without folding.

    They are the same convolutions either way (the same weights; outputs equal to float rounding).
    Folding frames or pixels into the batch costs two copies of the activations per convolution.
    On a CPU that is 1.07-1.19x of a training step on one thread and 1.66x on two, and 1.32x / 1.49x
    of a forward pass (64 px preset, ``benchmarks/bench_video_conv_layout.py``). So a CPU skips the copies.
    On a GPU the copies are cheap and per-frame 2-D kernels are the tuned ones, so the folded form stays there; it was
    not timed there.
    """
    return x.device.type == "cpu"


class Temporal(nn.Module):
    """Dense Conv1d over frames (kernel 3, zero padding), initialised to the identity (AVDC: ``dirac_``)."""

    def __init__(self, channels: int):
        super().__init__()
        self.conv = nn.Conv1d(channels, channels, 3, padding=1)
        nn.init.dirac_(self.conv.weight)
        nn.init.zeros_(self.conv.bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # (b c f h w) -> (b c f h w)
        return self.on_view(x) if as_3d(x) else self.folded(x)

    def folded(self, x: torch.Tensor) -> torch.Tensor:
        """The Conv1d on every pixel's frames, pixels folded into the batch."""
        b, _, _, h, w = x.shape
        y = self.conv(rearrange(x, "b c f h w -> (b h w) c f"))
        return rearrange(y, "(b h w) c f -> b c f h w", b=b, h=h, w=w)

    def on_view(self, x: torch.Tensor) -> torch.Tensor:
        """The same Conv1d as a 3 x 1 Conv2d over the (b c f (h w)) view of ``x``: no copy, and on a
        CPU 2-3x faster than the equal 3 x 1 x 1 Conv3d (``benchmarks/bench_video_conv_layout.py``)."""
        b, c, f, h, w = x.shape
        y = F.conv2d(x.reshape(b, c, f, h * w), self.conv.weight[..., None], self.conv.bias, padding=(1, 0))
        return y.view(b, -1, f, h, w)


class PerFrame(nn.Module):
    """A 2-D module applied to every frame, then (optionally) ``Temporal``: AVDC's pseudo-3-D layer."""

    def __init__(self, spatial: nn.Module, temporal_channels: int | None):
        super().__init__()
        self.spatial = spatial
        self.temporal = Temporal(temporal_channels) if temporal_channels else None
        # A plain zero-padded Conv2d can run as a 1 x k x k Conv3d; diffusers' resampling modules cannot.
        self.unfoldable = (
            isinstance(spatial, nn.Conv2d) and spatial.padding_mode == "zeros" and not isinstance(spatial.padding, str)
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # (b c f h w) -> (b c' f h' w')
        y = self.as_conv3d(x) if self.unfoldable and as_3d(x) else self.folded(x)
        return y if self.temporal is None else self.temporal(y)

    def folded(self, x: torch.Tensor) -> torch.Tensor:
        """The 2-D module on every frame, frames folded into the batch."""
        b = x.shape[0]
        y = self.spatial(rearrange(x, "b c f h w -> (b f) c h w"))
        return rearrange(y, "(b f) c h w -> b c f h w", b=b)

    def as_conv3d(self, x: torch.Tensor) -> torch.Tensor:
        """A spatial Conv2d as a 1 x k x k Conv3d over (f h w), with no copy of ``x``."""
        c = self.spatial
        return F.conv3d(
            x,
            c.weight[:, :, None],
            c.bias,
            stride=(1, *c.stride),
            padding=(0, *c.padding),
            dilation=(1, *c.dilation),
            groups=c.groups,
        )


def conv3x3(cin: int, cout: int) -> PerFrame:
    return PerFrame(nn.Conv2d(cin, cout, 3, padding=1), cout)


class ResBlock(nn.Module):
    """GroupNorm-SiLU-conv, + the embedding, GroupNorm-SiLU-dropout-conv, + skip (guided-diffusion's ResBlock)."""

    def __init__(self, cin: int, cout: int, emb_dim: int, groups: int, dropout: float = 0.0):
        super().__init__()
        self.norm1 = nn.GroupNorm(groups, cin)
        self.conv1 = conv3x3(cin, cout)
        self.emb_proj = nn.Linear(emb_dim, cout)
        self.norm2 = nn.GroupNorm(groups, cout)
        self.dropout = nn.Dropout(dropout)
        self.conv2 = conv3x3(cout, cout)
        self.skip = nn.Identity() if cin == cout else nn.Conv3d(cin, cout, 1)  # 1 x 1, no temporal part (AVDC)

    def forward(self, x: torch.Tensor, emb: torch.Tensor) -> torch.Tensor:  # (b c f h w), (b e)
        h = self.conv1(F.silu(self.norm1(x)))
        h = h + self.emb_proj(F.silu(emb))[:, :, None, None, None]
        h = self.conv2(self.dropout(F.silu(self.norm2(h))))
        return self.skip(x) + h


class SpatialAttention(nn.Module):
    """Per-frame self-attention (heads of ``head_dim``), and with a context, cross-attention to it."""

    def __init__(self, channels: int, head_dim: int, groups: int, context_dim: int | None = None):
        from diffusers.models.attention_processor import Attention

        super().__init__()
        heads = max(1, channels // head_dim)
        common = dict(
            heads=heads, dim_head=channels // heads, bias=True, norm_num_groups=groups, residual_connection=True
        )
        self.self_attn = Attention(channels, **common)
        self.cross_attn = Attention(channels, cross_attention_dim=context_dim, **common) if context_dim else None

    def forward(self, x: torch.Tensor, context: torch.Tensor | None = None) -> torch.Tensor:
        """(b c f h w), (b m d) context (read only with cross-attention) -> (b c f h w)."""
        b, f = x.shape[0], x.shape[2]
        y = self.self_attn(rearrange(x, "b c f h w -> (b f) c h w"))
        if self.cross_attn is not None:
            y = self.cross_attn(y, encoder_hidden_states=context.repeat_interleave(f, dim=0))
        return rearrange(y, "(b f) c h w -> b c f h w", b=b)


class Level(nn.Module):
    """One UNet level's ResNet blocks (each followed by attention where the level has it) and its resampling."""

    def __init__(self, blocks: list[ResBlock], attentions: list[SpatialAttention] | None, resample: nn.Module | None):
        super().__init__()
        self.blocks = nn.ModuleList(blocks)
        self.attentions = nn.ModuleList(attentions) if attentions else None
        self.resample = resample


def _down_levels(
    channels, widths, res_blocks, attention_factors, downsample, emb_dim, groups, dropout, head_dim, context_dim
):
    """The UNet's down path: ``res_blocks`` ResNet blocks per level, attention where the downsampling factor
    is listed, a spatial downsampling between levels. Returns the levels, the skip widths, the last width
    and the last factor."""
    skips, ch, ds = [channels], channels, 1
    levels = nn.ModuleList()
    for i, width in enumerate(widths):
        blocks, attns = [], []
        for _ in range(res_blocks):
            blocks.append(ResBlock(ch, width, emb_dim, groups, dropout))
            ch = width
            if ds in attention_factors:
                attns.append(SpatialAttention(ch, head_dim, groups, context_dim))
            skips.append(ch)
        last = i == len(widths) - 1
        # space only; "op": one name per weight
        down = None if last else PerFrame(downsample(ch, use_conv=True, padding=1, name="op"), ch)
        levels.append(Level(blocks, attns, down))
        if not last:
            skips.append(ch)
            ds *= 2
    return levels, skips, ch, ds


def _up_levels(
    ch, widths, res_blocks, attention_factors, skips, ds, upsample, emb_dim, groups, dropout, head_dim, context_dim
):
    """The UNet's up path: ``res_blocks`` + 1 ResNet blocks per level, each reading one skip connection,
    attention where the factor is listed, a spatial upsampling between levels. Returns the levels and
    the last width."""
    levels = nn.ModuleList()
    for i, width in reversed(list(enumerate(widths))):
        blocks, attns = [], []
        for _ in range(res_blocks + 1):
            blocks.append(ResBlock(ch + skips.pop(), width, emb_dim, groups, dropout))
            ch = width
            if ds in attention_factors:
                attns.append(SpatialAttention(ch, head_dim, groups, context_dim))
        up = PerFrame(upsample(ch, use_conv=True), ch) if i > 0 else None
        levels.append(Level(blocks, attns, up))
        ds //= 2
    return levels, ch


class AVDCUNet(nn.Module):
    """(b in f h w) frames, (b) steps, (b m d) conditioning latents -> (b out f h w).

    ``h`` and ``w`` must be divisible by 2 ** (levels - 1); any number of frames.
    """

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        channels: int,
        channel_mults: list[int],
        res_blocks: int,
        attention_factors: list[int],
        head_dim: int,
        groups: int,
        cond_dim: int,
        cond_mode: str = "pooled",
        dropout: float = 0.0,
    ):
        from diffusers.models.downsampling import Downsample2D
        from diffusers.models.embeddings import TimestepEmbedding, Timesteps
        from diffusers.models.upsampling import Upsample2D

        super().__init__()
        if cond_mode not in COND_MODES:
            raise ValueError(f"cond_mode must be one of {COND_MODES}, got {cond_mode!r}")
        self.cond_mode = cond_mode
        emb_dim = 4 * channels  # AVDC: time_embed_dim = 4 x model_channels
        context_dim = cond_dim if cond_mode == "cross_attention" else None
        # 1. Timestep embedding; the pooled conditioning is added to it (AVDC's only conditioning path).
        self.time_proj = Timesteps(channels, flip_sin_to_cos=True, downscale_freq_shift=0)  # cos first, AVDC's
        self.time_embedding = TimestepEmbedding(channels, emb_dim)
        self.cond_proj = nn.Linear(cond_dim, emb_dim) if cond_mode == "pooled" else None
        # 2. Down: res_blocks ResNet blocks per level, attention where the downsampling factor is listed.
        self.conv_in = conv3x3(in_channels, channels)
        widths = [channels * m for m in channel_mults]
        blocks = dict(emb_dim=emb_dim, groups=groups, dropout=dropout, head_dim=head_dim, context_dim=context_dim)
        self.down, skips, ch, ds = _down_levels(channels, widths, res_blocks, attention_factors, Downsample2D, **blocks)
        # 3. Middle: ResNet, attention, ResNet.
        self.mid = Level(
            [ResBlock(ch, ch, emb_dim, groups, dropout), ResBlock(ch, ch, emb_dim, groups, dropout)],
            [SpatialAttention(ch, head_dim, groups, context_dim)],
            None,
        )
        # 4. Up: res_blocks + 1 ResNet blocks per level, each reading one skip connection.
        self.up, ch = _up_levels(ch, widths, res_blocks, attention_factors, skips, ds, Upsample2D, **blocks)
        # 5. Out.
        self.norm_out = nn.GroupNorm(groups, ch)
        self.conv_out = conv3x3(ch, out_channels)
        self.levels = len(widths)

    def embed(self, timestep: torch.Tensor, context: torch.Tensor) -> torch.Tensor:
        """(b) steps, (b m d) latents -> (b e): the timestep embedding, + Linear(mean of the latents) when pooled."""
        emb = self.time_embedding(self.time_proj(timestep).to(self.time_embedding.linear_1.weight.dtype))
        if self.cond_proj is not None:
            emb = emb + self.cond_proj(context.mean(dim=1))
        return emb

    def forward(self, sample: torch.Tensor, timestep: torch.Tensor, context: torch.Tensor) -> torch.Tensor:
        """(b in f h w), (b) steps, (b m d) latents -> (b out f h w)."""
        return self.run(sample, self.embed(timestep, context), context)

    def run(self, sample: torch.Tensor, emb: torch.Tensor, context: torch.Tensor) -> torch.Tensor:
        """The UNet body on a given embedding (b e): ``forward`` is ``run(sample, embed(t, context), context)``."""
        down = 2 ** (self.levels - 1)
        if sample.ndim != 5 or sample.shape[-1] % down or sample.shape[-2] % down:
            raise ValueError(
                f"UNet input must be (b c f h w) with h and w divisible by {down}, got {tuple(sample.shape)}"
            )
        ctx = context if self.cond_mode == "cross_attention" else None
        x = self.conv_in(sample)
        skips = [x]
        for level in self.down:
            x = _blocks(level, x, emb, ctx, skips)
            if level.resample is not None:
                x = level.resample(x)
                skips.append(x)
        x = self.mid.blocks[0](x, emb)
        x = self.mid.attentions[0](x, ctx)
        x = self.mid.blocks[1](x, emb)
        for level in self.up:
            for j, block in enumerate(level.blocks):
                x = block(torch.cat([x, skips.pop()], dim=1), emb)
                if level.attentions is not None:
                    x = level.attentions[j](x, ctx)
            if level.resample is not None:
                x = level.resample(x)
        return self.conv_out(F.silu(self.norm_out(x)))


def _blocks(level: Level, x: torch.Tensor, emb: torch.Tensor, ctx: torch.Tensor | None, skips: list) -> torch.Tensor:
    for j, block in enumerate(level.blocks):
        x = block(x, emb)
        if level.attentions is not None:
            x = level.attentions[j](x, ctx)
        skips.append(x)
    return x
