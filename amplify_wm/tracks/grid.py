"""The re-seeded query grid and coordinate conventions.

Shape legend: t - frames, h - track horizon, n - points, s - grid side.

Conventions:
- Pixel coordinates are continuous, the image spans [0, W] x [0, H]; pixel (i, j) covers
  [j, j+1) x [i, i+1).
- Internally tracks are normalised (row, col) in [-1, 1]: ``norm = (p - H/2) / (H/2)``.
- On disk tracks are (x, y) = (col, row) pixels, in our or the authors' point order and pixel
  convention: ``amplify_wm.tracks.io.decode_points`` is the one conversion.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline


def grid_points(grid_size: int = 20) -> np.ndarray:
    """Uniform grid at normalised positions ±(1 − 1/s), row-major (point r * s + c).  Returns (s*s 2) (row, col)."""
    if grid_size < 1:
        raise ValueError(f"grid_size must be >= 1, got {grid_size}")
    axis = np.linspace(-1 + 1 / grid_size, 1 - 1 / grid_size, grid_size, dtype=np.float32)
    rows, cols = np.meshgrid(axis, axis, indexing="ij")
    return np.stack([rows.ravel(), cols.ravel()], axis=-1)


def normalise(rc_pixels: np.ndarray, image_size: tuple[int, int]) -> np.ndarray:
    """(… 2) (row, col) pixels -> normalised (row, col) in [-1, 1] (clamped)."""
    half = np.asarray(image_size, dtype=np.float32) / 2
    return np.clip((rc_pixels - half) / half, -1.0, 1.0).astype(np.float32)


def unnormalise(rc_norm: np.ndarray, image_size: tuple[int, int]) -> np.ndarray:
    """(… 2) normalised (row, col) -> (row, col) pixels."""
    half = np.asarray(image_size, dtype=np.float32) / 2
    return (rc_norm * half + half).astype(np.float32)


def resample_horizon(tracks: np.ndarray, horizon: int) -> np.ndarray:
    """Resample tracks in time with a cubic spline (paper appendix "Preprocessing": Bridge 5 Hz,
    4 frames -> 16 steps).  tracks: (… h_src n 2) with time on axis -3.  Returns (… horizon n 2).
    """
    h_src = tracks.shape[-3]
    if h_src == horizon:
        return tracks
    if h_src < 2:
        raise ValueError(f"need at least 2 tracked frames to resample, got {h_src}")
    src_t = np.linspace(0.0, 1.0, h_src)
    dst_t = np.linspace(0.0, 1.0, horizon)
    spline = CubicSpline(src_t, tracks, axis=-3)
    return spline(dst_t).astype(tracks.dtype)


def windows_with_padding(num_frames: int, horizon: int) -> np.ndarray:
    """Frame indices of every re-seeded window; the video is padded by repeating its last frame.
    Returns (t h) int64: row t holds t, t+1, … clamped to num_frames − 1."""
    idx = np.arange(num_frames)[:, None] + np.arange(horizon)[None, :]
    return np.minimum(idx, num_frames - 1)
