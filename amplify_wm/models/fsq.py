"""Finite Scalar Quantization (Mentzer et al. 2023, "FSQ: VQ-VAE Made Simple").

Shape legend: b - any leading dims, d - FSQ dimensions (``len(levels)``), k - codebook size.

Each of the ``d`` channels is squashed to a bounded interval and rounded to one of ``levels[i]``
integer values; the implicit codebook is the product grid, ``prod(levels)`` codes. Rounding uses
the straight-through estimator, so gradients see ``bound(z) / half_width`` (paper §3).

Codes are the normalised grid values in [-1, 1]: ``(zhat - L // 2) / (L // 2)`` with
``zhat in {0, …, L - 1}``. For even ``L`` the grid is asymmetric (e.g. L = 8: -1 … 3/4), as in
the paper's reference code and vector-quantize-pytorch. AMPLIFY's default ``levels = [8, 8, 6, 5]``
gives 1920 codes.
"""

from __future__ import annotations

import math

import torch
from torch import nn


def round_ste(z: torch.Tensor) -> torch.Tensor:
    """Round to the nearest integer; the backward pass is the identity (straight-through)."""
    return z + (z.round() - z).detach()


class FSQ(nn.Module):
    """Finite Scalar Quantizer with the implicit codebook ``prod(levels)``.

    ``forward(z)`` maps ``z`` (b... d) to ``(codes (b... d) float32 in [-1, 1], indices (b...) int64)``.
    """

    def __init__(self, levels: list[int] | tuple[int, ...], eps: float = 1e-3):
        super().__init__()
        levels = list(levels)
        if not levels:
            raise ValueError("FSQ levels must be a non-empty list of ints >= 2, got []")
        for level in levels:
            if isinstance(level, bool) or not isinstance(level, int) or level < 2:
                raise ValueError(f"every FSQ level must be an int >= 2, got {level!r} in levels={levels}")
        if not eps >= 0:
            raise ValueError(f"FSQ eps must be >= 0, got {eps}")
        self.levels = levels
        self.eps = float(eps)
        self.register_buffer("_levels", torch.tensor(levels, dtype=torch.int64), persistent=False)
        # Mixed-radix basis: index = sum_i zhat_i * prod(levels[:i]).
        basis = torch.cumprod(torch.tensor([1] + levels[:-1], dtype=torch.int64), dim=0)
        self.register_buffer("_basis", basis, persistent=False)

    @property
    def dim(self) -> int:
        """Number of quantised channels (``len(levels)``)."""
        return len(self.levels)

    @property
    def codebook_size(self) -> int:
        """Number of codes in the implicit codebook (``prod(levels)``)."""
        return math.prod(self.levels)

    def _half_width(self) -> torch.Tensor:  # (d) int64
        return self._levels // 2

    def _check_last_dim(self, name: str, x: torch.Tensor) -> None:
        if x.ndim < 1 or x.shape[-1] != self.dim:
            raise ValueError(
                f"FSQ: {name} must have shape (..., {self.dim}) for levels={self.levels}, got {tuple(x.shape)}"
            )

    def bound(
        self,
        z: torch.Tensor,  # (b... d)
    ) -> torch.Tensor:  # (b... d)
        """Squash ``z`` so that rounding yields exactly ``levels[i]`` values per channel.

        The ``atanh`` shift centres even levels so that the rounded values are
        ``-L/2 … L/2 - 1``; ``eps`` keeps the extremes from rounding past the grid.
        """
        levels = self._levels.to(z.dtype)
        half_l = (levels - 1) * (1 + self.eps) / 2
        offset = torch.where(self._levels % 2 == 0, 0.5, 0.0).to(z.dtype)
        shift = torch.atanh(offset / half_l)
        return torch.tanh(z + shift) * half_l - offset

    def quantize(
        self,
        z: torch.Tensor,  # (b... d)
    ) -> torch.Tensor:  # (b... d) codes in [-1, 1]
        """Bound, round (straight-through) and normalise to codes in [-1, 1]."""
        half_width = self._half_width().to(z.dtype)
        return round_ste(self.bound(z)) / half_width

    def codes_to_indices(
        self,
        codes: torch.Tensor,  # (b... d) codes in [-1, 1]
    ) -> torch.Tensor:  # (b...) int64
        """Codes on the grid -> flat codebook indices in [0, codebook_size)."""
        self._check_last_dim("codes", codes)
        half_width = self._half_width()
        zhat = (codes.float() * half_width + half_width).round().to(torch.int64)
        return (zhat * self._basis).sum(dim=-1)

    def indices_to_codes(
        self,
        indices: torch.Tensor,  # (b...) int
    ) -> torch.Tensor:  # (b... d) float32
        """Flat codebook indices -> codes in [-1, 1] (float32)."""
        if indices.is_floating_point() or indices.is_complex() or indices.dtype == torch.bool:
            raise ValueError(f"FSQ: indices must be an integer tensor, got dtype {indices.dtype}")
        if indices.numel() and (int(indices.min()) < 0 or int(indices.max()) >= self.codebook_size):
            raise ValueError(
                f"FSQ: indices of shape {tuple(indices.shape)} must lie in [0, {self.codebook_size}), "
                f"got range [{int(indices.min())}, {int(indices.max())}]"
            )
        zhat = (indices.to(torch.int64)[..., None] // self._basis) % self._levels
        half_width = self._half_width()
        return ((zhat - half_width) / half_width).to(torch.float32)

    def implicit_codebook(self) -> torch.Tensor:  # (k d) float32
        """Every code, row ``i`` being the code of index ``i``."""
        indices = torch.arange(self.codebook_size, device=self._levels.device)
        return self.indices_to_codes(indices)

    def forward(
        self,
        z: torch.Tensor,  # (b... d)
    ) -> tuple[torch.Tensor, torch.Tensor]:  # codes (b... d) float32, indices (b...) int64
        """Quantise ``z``; always computed in float32 (rounding in bf16/fp16 would merge codes)."""
        self._check_last_dim("z", z)
        with torch.autocast(device_type=z.device.type, enabled=False):
            codes = self.quantize(z.float())
            indices = self.codes_to_indices(codes)
        return codes, indices
