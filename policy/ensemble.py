"""Turning predicted action chunks into one action per control step, batched over environments.

Shape legend: b - environments, c - chunk steps, a - action dim.

Two ways, both with the same two calls (``needs_chunk`` then ``update``):

- ``TemporalEnsembler`` (ACT, Zhao et al. 2023; as the AMPLIFY reference's inverse
  dynamics): a new chunk is predicted at every step; the action for step t is the weighted mean
  of every stored chunk's prediction for step t, with weight ``exp(-decay * i)`` where i = 0 is
  the OLDEST prediction (so older predictions weigh slightly more, as in ACT).
- ``ChunkExecutor``: predict a chunk, execute its first k actions open-loop, then predict again.

Both keep per-environment state, so ``reset(mask)`` restarts only the environments in ``mask``.
``ExecutionConfig`` picks one (and how the forward model samples its plans); a bundle stores its
defaults (``policy.bundle``), the runtime reads them (``policy.runtime``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import torch


@dataclasses.dataclass
class ExecutionConfig:
    """How predicted chunks become actions, and how the forward model plans."""

    # ensemble = ACT temporal ensembling, a new chunk every step (the paper's and the reference's);
    # chunk = execute the first `k` actions of each chunk open-loop.
    mode: Literal["ensemble", "chunk"] = "ensemble"
    decay: float = 0.01  # ensembling weight exp(-decay * i), i = 0 the oldest prediction (ACT)
    k: int = 8  # actions executed per chunk in `chunk` mode
    temperature: float = 0.0  # forward model plan: 0 = greedy (the paper's setting)
    top_k: int | None = None
    seed: int = 0  # generator for sampled plans and sampling heads

    def __post_init__(self):
        if self.mode not in ("ensemble", "chunk"):
            raise ValueError(f"execution mode must be 'ensemble' or 'chunk', got {self.mode!r}")
        if not self.decay >= 0:
            raise ValueError(f"decay must be >= 0, got {self.decay}")
        if self.k < 1:
            raise ValueError(f"k must be >= 1, got {self.k}")
        if self.temperature < 0:
            raise ValueError(f"temperature must be >= 0, got {self.temperature}")


def _check_chunk(chunk: torch.Tensor, chunk_size: int | None, batch: int | None, where: str) -> None:
    if not isinstance(chunk, torch.Tensor) or chunk.ndim != 3:
        shape = tuple(chunk.shape) if isinstance(chunk, torch.Tensor) else type(chunk).__name__
        raise ValueError(f"{where}: the action chunk must be a (b, chunk, action_dim) tensor, got {shape}")
    if chunk_size is not None and chunk.shape[1] < chunk_size:
        raise ValueError(f"{where}: chunk has {chunk.shape[1]} steps, expected at least {chunk_size}")
    if batch is not None and chunk.shape[0] != batch:
        raise ValueError(
            f"{where}: chunk is for {chunk.shape[0]} environments, the state holds {batch}; "
            "call reset() when the number of environments changes"
        )
    if not torch.isfinite(chunk).all():
        raise ValueError(f"{where}: the action chunk holds NaN/inf values")


def _mask(mask, batch: int, device) -> torch.Tensor:
    mask = torch.as_tensor(mask, dtype=torch.bool, device=device)
    if mask.shape != (batch,):
        raise ValueError(f"reset mask must be ({batch},) bool, one per environment, got shape {tuple(mask.shape)}")
    return mask


class TemporalEnsembler:
    """ACT temporal ensembling, batched over environments.

    Kept as a running weighted mean per future step (exact, O(b c a) per step): ``mean[:, k]``
    averages the ``count[:, k]`` predictions made so far for step t + k. A prediction that is
    the n-th (0-based, oldest first) for its step gets weight ``exp(-decay * n)``, so

        mean_new = (mean * W(n) + exp(-decay * n) * x) / W(n + 1),   W(n) = sum_{i<n} exp(-decay * i).
    """

    def __init__(self, chunk_size: int, decay: float = 0.01):
        if chunk_size < 1:
            raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
        if not decay >= 0 or not math.isfinite(decay):
            raise ValueError(f"decay must be a finite number >= 0, got {decay}")
        self.chunk_size = int(chunk_size)
        self.decay = float(decay)
        i = torch.arange(self.chunk_size + 1, dtype=torch.float64)
        self._w = torch.exp(-self.decay * i)  # (c+1) weight of the n-th prediction
        self._cum = torch.cat([torch.zeros(1, dtype=torch.float64), self._w.cumsum(0)])  # (c+2) W(n)
        self.mean: torch.Tensor | None = None  # (b c a) float64
        self.count: torch.Tensor | None = None  # (b c) int64

    def reset(self, mask=None) -> None:
        """Forget every environment's chunks (``mask`` None) or only those where ``mask`` (b,) is true."""
        if mask is None or self.mean is None:
            self.mean = self.count = None
            return
        m = _mask(mask, self.mean.shape[0], self.mean.device)
        self.mean[m] = 0.0
        self.count[m] = 0

    def needs_chunk(self, batch: int) -> torch.Tensor:
        """(b,) bool: every environment takes a new chunk at every step."""
        return torch.ones(batch, dtype=torch.bool)

    def update(self, chunk: torch.Tensor) -> torch.Tensor:
        """Add this step's chunk (b c a) and return the ensembled action for this step (b a)."""
        _check_chunk(chunk, self.chunk_size, None if self.mean is None else self.mean.shape[0], "TemporalEnsembler")
        x = chunk[:, : self.chunk_size].to(torch.float64)  # (b c a)
        if self.mean is None:
            b, _, a = x.shape
            self.mean = torch.zeros(b, self.chunk_size, a, dtype=torch.float64, device=x.device)
            self.count = torch.zeros(b, self.chunk_size, dtype=torch.int64, device=x.device)
        elif x.shape[2] != self.mean.shape[2]:
            raise ValueError(f"TemporalEnsembler: action_dim changed from {self.mean.shape[2]} to {x.shape[2]}")
        w = self._w.to(x.device)[self.count][..., None]  # (b c 1) weight of this prediction
        before = self._cum.to(x.device)[self.count][..., None]  # (b c 1) W(n)
        self.mean = (self.mean * before + w * x) / (before + w)
        self.count = self.count + 1
        action = self.mean[:, 0].clone()  # (b a)
        # Shift: step t is done; t + 1 becomes index 0, and the last slot has no prediction yet.
        self.mean = torch.cat([self.mean[:, 1:], torch.zeros_like(self.mean[:, :1])], dim=1)
        self.count = torch.cat([self.count[:, 1:], torch.zeros_like(self.count[:, :1])], dim=1)
        return action.to(chunk.dtype)


class ChunkExecutor:
    """Execute the first ``k`` actions of each chunk open-loop, then take a new chunk; batched.

    Environments that are reset mid-way take a new chunk at their next step while the others
    finish their current one, so ``needs_chunk`` can differ across environments.
    """

    def __init__(self, k: int, chunk_size: int | None = None):
        if k < 1:
            raise ValueError(f"k must be >= 1, got {k}")
        if chunk_size is not None and k > chunk_size:
            raise ValueError(f"k ({k}) cannot exceed the chunk size ({chunk_size})")
        self.k = int(k)
        self.chunk_size = chunk_size
        self.chunks: torch.Tensor | None = None  # (b k a) the actions being executed
        self.step: torch.Tensor | None = None  # (b,) int64 index of the next action; k = exhausted

    def reset(self, mask=None) -> None:
        if mask is None or self.chunks is None:
            self.chunks = self.step = None
            return
        m = _mask(mask, self.chunks.shape[0], self.chunks.device)
        self.step[m] = self.k

    def needs_chunk(self, batch: int) -> torch.Tensor:
        """(b,) bool: the environments whose current chunk is used up (all, before the first step)."""
        if self.step is None:
            return torch.ones(batch, dtype=torch.bool)
        if self.step.shape[0] != batch:
            raise ValueError(
                f"ChunkExecutor holds {self.step.shape[0]} environments, asked for {batch}; "
                "call reset() when the number of environments changes"
            )
        return (self.step >= self.k).cpu()

    def update(self, chunk: torch.Tensor | None) -> torch.Tensor:
        """Return this step's action (b a). ``chunk`` (b c a) is required when any environment
        ``needs_chunk``; its rows for the other environments are ignored."""
        if self.chunks is None:
            if chunk is None:
                raise ValueError("ChunkExecutor: the first step needs a chunk")
            _check_chunk(chunk, self.k, None, "ChunkExecutor")
            self.chunks = chunk[:, : self.k].clone()
            self.step = torch.zeros(chunk.shape[0], dtype=torch.int64, device=chunk.device)
        else:
            need = self.step >= self.k
            if need.any():
                if chunk is None:
                    raise ValueError(
                        f"ChunkExecutor: environments {need.nonzero().flatten().tolist()} need a new chunk"
                    )
                _check_chunk(chunk, self.k, self.chunks.shape[0], "ChunkExecutor")
                self.chunks[need] = chunk[need, : self.k].to(self.chunks.dtype)
                self.step[need] = 0
        rows = torch.arange(self.chunks.shape[0], device=self.chunks.device)
        action = self.chunks[rows, self.step].clone()  # (b a)
        self.step = self.step + 1
        return action
