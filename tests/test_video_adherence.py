"""Motion adherence: tracking a clip and scoring its motion against reference tracks, on known shifts."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from amplify_wm.tracks.grid import grid_points
from video_diffusion.adherence import adherence, adherence_summary, clip_tracks

SIZE = (128, 128)  # the tracks' frame size


def shifted_clip(frames: int = 5, shift: int = 2, size: int = 64, seed: int = 0) -> torch.Tensor:
    """(1 f 3 size size) in [0, 1]: a smooth random texture moving right by ``shift`` px per frame (no wrap)."""
    import cv2

    rng = np.random.default_rng(seed)
    margin = shift * frames + 4
    big = cv2.GaussianBlur(rng.random((size, size + 2 * margin)).astype(np.float32), (0, 0), 1.5)
    big = (big - big.min()) / (big.max() - big.min())
    clip = [big[:, margin - shift * k : margin - shift * k + size] for k in range(frames)]  # content moves right
    return torch.from_numpy(np.stack(clip))[None, :, None].expand(-1, -1, 3, -1, -1).contiguous()


def moved(per_frame_px: float, frames: int = 5) -> np.ndarray:
    """(1 f n 2) the grid moved right by ``per_frame_px`` pixels of the 128 px tracks per frame."""
    grid = grid_points(20)
    steps = np.arange(frames, dtype=np.float32)[:, None, None] * np.array([0.0, per_frame_px / 64], np.float32)
    return (grid[None] + steps)[None]


def test_a_clip_shifting_by_a_known_amount_scores_the_known_adherence():
    # 2 px per frame at 64 px is 4 px per frame at the tracks' 128 px.
    tracks = clip_tracks(shifted_clip(), SIZE)
    assert tracks.shape == (1, 5, 400, 2)
    true = moved(4.0)
    inner = np.abs(grid_points(20)).max(-1) < 0.8  # away from the borders, where frames gain new content
    right = adherence(tracks[:, :, inner], true[:, :, inner], true[:, :, inner], SIZE)
    assert right["delta_auc"][0] > 0.97 and right["pixel_accuracy"][0] > 0.6
    # Against zero motion the column error is 4, 8, 12, 16 px at frames 1-4 and the row error 0:
    # Δ_AUC = 0.5 (rows) + 0.5 * (6 + 2 + 0 + 0) / 40 (columns, tolerances 1..10 px) = 0.6;
    # pixel accuracy = 0.5 (only the rows are within half a pixel).
    zero = np.repeat(true[:, :1], 5, axis=1)
    wrong = adherence(tracks[:, :, inner], zero[:, :, inner], true[:, :, inner], SIZE)
    assert wrong["delta_auc"][0] == pytest.approx(0.6, abs=0.02)
    assert wrong["pixel_accuracy"][0] == pytest.approx(0.5, abs=0.02)
    # A clip that does not move scores what zero motion scores against the true motion.
    still = clip_tracks(shifted_clip(shift=0), SIZE)
    assert adherence(still[:, :, inner], true[:, :, inner], true[:, :, inner], SIZE)["delta_auc"][0] == pytest.approx(
        0.6, abs=0.02
    )


def test_adherence_scores_only_moving_points_and_skips_clips_where_nothing_moves():
    true = np.concatenate([moved(4.0), np.repeat(moved(0.0)[:, :1], 5, axis=1)])  # clip 1 is still
    scores = adherence(true.copy(), true, true, SIZE)
    assert scores["delta_auc"][0] == 1.0 and np.isnan(scores["delta_auc"][1])
    summary = adherence_summary(scores)
    assert summary["n"] == 1 and summary["delta_auc"] == 1.0
    with pytest.raises(ValueError, match="share one"):
        adherence(true[:, :3], true, true, SIZE)
    with pytest.raises(ValueError, match="f >= 2"):
        clip_tracks(torch.zeros(1, 1, 3, 8, 8), SIZE)
