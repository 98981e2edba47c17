"""Transformer blocks shared by the tokenizer, the forward model and the inverse model.

Shape legend: b - batch, s - query positions, m - key/value (memory) positions, d - width,
h - heads, k - head width.

One pre-norm block with optional cross-attention, written over
``F.scaled_dot_product_attention`` so that masks are explicit boolean matrices (True = may
attend) and self-attention can keep a key/value cache for incremental decoding.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from einops import rearrange
from torch import nn


class KVCache:
    """Keys and values of the positions decoded so far, one entry per layer.

    With ``capacity`` (the longest sequence to be decoded) each layer's buffer (b h capacity k) is
    allocated once, at its first append, and later appends write their new positions in place:
    a decoding step copies only what it adds. Without it the cache grows by concatenation, which
    copies the whole cache at every step.
    """

    def __init__(self, capacity: int | None = None) -> None:
        self.capacity = capacity
        self.keys: dict[int, torch.Tensor] = {}  # layer -> (b h capacity k) or (b h m k)
        self.values: dict[int, torch.Tensor] = {}
        self.lengths: dict[int, int] = {}  # layer -> positions filled

    def append(self, layer: int, k: torch.Tensor, v: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Add (b h n k) keys and values; returns all of this layer's so far, (b h m k)."""
        if self.capacity is None:
            if layer in self.keys:
                k = torch.cat([self.keys[layer], k], dim=2)
                v = torch.cat([self.values[layer], v], dim=2)
            self.keys[layer], self.values[layer] = k, v
            return k, v
        start = self.lengths.get(layer, 0)
        end = start + k.shape[2]
        if end > self.capacity:
            raise ValueError(f"KV cache of capacity {self.capacity} cannot hold {end} positions")
        if layer not in self.keys:
            b, h, _, d = k.shape
            self.keys[layer] = k.new_empty(b, h, self.capacity, d)
            self.values[layer] = v.new_empty(b, h, self.capacity, d)
        self.keys[layer][:, :, start:end] = k
        self.values[layer][:, :, start:end] = v
        self.lengths[layer] = end
        return self.keys[layer][:, :, :end], self.values[layer][:, :, :end]


class Attention(nn.Module):
    def __init__(self, dim: int, heads: int, dropout: float = 0.0, context_dim: int | None = None):
        super().__init__()
        if dim % heads:
            raise ValueError(f"hidden size {dim} is not divisible by heads {heads}")
        self.heads = heads
        self.dropout = dropout
        self.q = nn.Linear(dim, dim)
        self.kv = nn.Linear(context_dim or dim, 2 * dim)
        self.out = nn.Linear(dim, dim)

    def forward(
        self,
        x: torch.Tensor,  # (b s d)
        context: torch.Tensor | None = None,  # (b m d_ctx); None = self-attention
        mask: torch.Tensor | None = None,  # (s m) or (b s m) bool, True = may attend
        cache: KVCache | None = None,
        layer: int = 0,
    ) -> torch.Tensor:
        q = rearrange(self.q(x), "b s (h k) -> b h s k", h=self.heads)
        k, v = rearrange(
            self.kv(x if context is None else context), "b m (two h k) -> two b h m k", two=2, h=self.heads
        )
        if cache is not None:
            k, v = cache.append(layer, k, v)
        if mask is not None and mask.ndim == 3:
            mask = mask[:, None]  # broadcast over heads
        y = F.scaled_dot_product_attention(q, k, v, attn_mask=mask, dropout_p=self.dropout if self.training else 0.0)
        return self.out(rearrange(y, "b h s k -> b s (h k)"))


def mlp(dim: int, dropout: float, ratio: int = 4) -> nn.Sequential:
    return nn.Sequential(nn.Linear(dim, ratio * dim), nn.GELU(), nn.Dropout(dropout), nn.Linear(ratio * dim, dim))


class Block(nn.Module):
    """Pre-norm transformer block.

    Without cross-attention: self-attention -> MLP. With it (a decoder block), the reference's
    order: self-attention -> MLP -> cross-attention to ``memory`` -> MLP, every sub-layer residual.
    """

    def __init__(self, dim: int, heads: int, dropout: float = 0.1, cross: bool = False, mlp_ratio: int = 4):
        super().__init__()
        self.norm1 = nn.LayerNorm(dim)
        self.attn = Attention(dim, heads, dropout)
        self.norm2 = nn.LayerNorm(dim)
        self.mlp = mlp(dim, dropout, mlp_ratio)
        self.cross = cross
        if cross:
            self.norm_x = nn.LayerNorm(dim)
            self.xattn = Attention(dim, heads, dropout)
            self.norm3 = nn.LayerNorm(dim)
            self.mlp_x = mlp(dim, dropout, mlp_ratio)
        self.drop = nn.Dropout(dropout)

    def forward(
        self,
        x: torch.Tensor,  # (b s d)
        mask: torch.Tensor | None = None,  # (s m) bool self-attention mask
        memory: torch.Tensor | None = None,  # (b m d) for cross-attention
        cache: KVCache | None = None,
        layer: int = 0,
    ) -> torch.Tensor:
        x = x + self.drop(self.attn(self.norm1(x), mask=mask, cache=cache, layer=layer))
        x = x + self.drop(self.mlp(self.norm2(x)))
        if self.cross:
            if memory is None:
                raise ValueError("a cross-attention block needs `memory`")
            x = x + self.drop(self.xattn(self.norm_x(x), context=memory))
            x = x + self.drop(self.mlp_x(self.norm3(x)))
        return x


def causal_mask(length: int, device=None) -> torch.Tensor:
    """(s s) bool: position i may attend to positions <= i."""
    return torch.ones(length, length, dtype=torch.bool, device=device).tril()
