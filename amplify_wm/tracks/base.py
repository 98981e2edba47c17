"""The tracker interface: every tracker turns one view of an episode into re-seeded tracks.

Shape legend: t - frames, h - horizon, n - points.
"""

from __future__ import annotations

import abc
from typing import Any

import numpy as np

from amplify_wm.errors import UserError


class TrackerUnavailable(UserError, RuntimeError):
    """A tracker whose package or weights are missing; the message says what to install or place."""


class Tracker(abc.ABC):
    """Tracks a grid re-seeded at every frame ``t`` through frames ``t .. t+horizon-1``, with the
    video padded at its end by repeating the last frame (paper appendix "Preprocessing")."""

    name: str = ""
    needs_sim: bool = False  # True when the episode must be loaded with simulator state

    @abc.abstractmethod
    def track(
        self,
        episode: dict[str, Any],
        view: str,
        queries: np.ndarray,  # (n 2) (row, col) pixels, the grid seeded at every frame
        horizon: int,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Returns tracks (t h n 2) (row, col) pixels float32 and visibility (t h n) bool."""


def pad_windows(positions: np.ndarray, valid_len: np.ndarray) -> np.ndarray:
    """Hold the last real position of every window for the steps past the video's end.
    positions: (t h …); valid_len: (t) number of real steps of window t."""
    t_idx = np.arange(positions.shape[0])
    for k in range(1, positions.shape[1]):
        past = valid_len <= k
        positions[t_idx[past], k] = positions[t_idx[past], valid_len[past] - 1]
    return positions
