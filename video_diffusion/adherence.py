"""Motion adherence: does a generated clip move as it should?

Shape legend: b - clips, f - frames of a clip (the given first one included), h w - model frame
size, H W - the tracks' frame size, n - grid points.

PSNR over a mostly static view cannot tell a clip whose arm moves the right way from a blurred
copy of its first frame. Adherence tracks the clip itself and scores its motion:

1. The clip's frames (the given first frame, then the generated ones) are resized to the tracks'
   frame size (128 px on Meta-World) and tracked with the project's optical-flow tracker
   (``OpenCVTracker``, DIS dense flow sampled at the points) from the 20 x 20 grid seeded on the
   first frame.
2. Those tracks are scored with the paper's track metrics (``amplify_wm.metrics.track_metrics``:
   Δ_AUC, pixel accuracy, in pixels of the tracks' frame size) against reference tracks at the
   clip's frame steps (``frame_steps``): ``vs_true``, the real clip's true (``sim``) tracks;
   ``vs_real``, the real clip at the model's size tracked alike (what the tracker sees the real
   clip do, its errors cancelled); ``vs_codes``, the tracks the conditioning codes decode to.
3. Only on the points the real clip moves (``moving_points`` of its true tracks at those steps, by
   more than 1 px), and without the first step (shared by construction).

Each clip gets one score (the mean over its moving point-steps); clips where nothing moves have
none. The real clip tracked alike, scored against its true tracks, is the tracker's ceiling
(``real`` in ``eval video``), and copying the first frame gives zero motion's score. DIS, not
Lucas-Kanade: on the main job's 32 px held-out clips (22 clips, tracked at 128 px) the real clip
scores Δ_AUC 0.688 against its true tracks with DIS and 0.577 with Lucas-Kanade (window 15),
where zero motion scores 0.609; the tracker's reach at such sizes is that small margin, which is
why ``vs_real`` stands beside ``vs_true``.
"""

from __future__ import annotations

import numpy as np
import torch

from amplify_wm.data import keys
from amplify_wm.metrics import moving_points, track_metrics
from amplify_wm.tracks.grid import grid_points, normalise, unnormalise

ADHERENCE_METRICS = ("delta_auc", "pixel_accuracy")
GRID = 20  # the paper's 20 x 20 grid


def _tracker():
    from amplify_wm.tracks.opencv import OpenCVTracker

    return OpenCVTracker(method="dis")


def clip_tracks(frames: torch.Tensor, image_size: tuple[int, int], tracker=None) -> np.ndarray:
    """(b f 3 h w) frames in [0, 1] (the first frame included) -> (b f n 2) normalised (row, col) tracks.

    Frames are resized to ``image_size`` (the tracks' frame size) before tracking, so the tracks are
    in the same pixels as the references they are scored against.
    """
    import cv2

    if frames.ndim != 5 or frames.shape[2] != 3 or frames.shape[1] < 2:
        raise ValueError(f"frames must be (b f 3 h w) with f >= 2, got {tuple(frames.shape)}")
    tracker = tracker or _tracker()
    h, w = image_size
    queries = unnormalise(grid_points(GRID), image_size)  # (n 2) (row, col) pixels
    uint8 = (frames.detach().float().clamp(0, 1) * 255).round().to(torch.uint8).permute(0, 1, 3, 4, 2).cpu().numpy()
    out = []
    for clip in uint8:  # (f h w 3)
        big = np.stack(
            [cv2.resize(f, (w, h), interpolation=cv2.INTER_CUBIC) if f.shape[:2] != (h, w) else f for f in clip]
        )
        rc, _ = tracker.track({keys.IMAGES: {"clip": big}}, "clip", queries, horizon=len(big))
        out.append(normalise(rc[0], image_size))  # window 0: seeded on the first frame, (f n 2)
    return np.stack(out)


def adherence(tracks: np.ndarray, reference: np.ndarray, true: np.ndarray, image_size: tuple[int, int]) -> dict:
    """Per clip, Δ_AUC and pixel accuracy of ``tracks`` against ``reference`` on the points ``true`` moves.

    All three (b f n 2) normalised; returns {metric: [score per clip]}, NaN for a clip with no moving point.
    """
    if not tracks.shape == reference.shape == true.shape:
        raise ValueError(
            f"tracks, reference and true tracks must share one (b f n 2) shape, got "
            f"{tracks.shape}, {reference.shape} and {true.shape}"
        )
    moving = moving_points(np.asarray(true, np.float64), image_size)  # (b f n)
    scores = {m: [] for m in ADHERENCE_METRICS}
    for j in range(len(tracks)):
        if not moving[j, 1:].any():
            for m in ADHERENCE_METRICS:
                scores[m].append(float("nan"))
            continue
        s = track_metrics(tracks[j], reference[j], image_size, valid=moving[j], include_first=False)
        for m in ADHERENCE_METRICS:
            scores[m].append(s[m])
    return scores


def adherence_summary(per_clip: dict[str, list[float]]) -> dict:
    """Mean and standard error over the clips that have moving points (n of them)."""
    out = {}
    for m, vals in per_clip.items():
        v = np.asarray(vals, np.float64)
        v = v[np.isfinite(v)]
        out[m] = float(v.mean()) if len(v) else None
        out[f"{m}_sem"] = float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else None
        out["n"] = int(len(v))
    return out


class AdherenceScores:
    """Per-clip adherence of every evaluated row, against the true tracks, the real clip's tracked ones and
    the tracks the codes decode to.

    ``add(row, clips, true, real, decoded)``: (b f 3 h w) clips in [0, 1] (first frame included),
    their (b f n 2) true tracks at the clips' frame steps, the real clips' tracks from ``track``
    (None: not scored against them) and the (b f n 2) tracks their conditioning codes decode to
    (None for a row without codes). Rows added in the same order of clips pair up.
    """

    def __init__(self, image_size: tuple[int, int]):
        self.image_size = tuple(image_size)
        self.scores: dict[str, dict[str, dict[str, list[float]]]] = {}
        self.tracker = _tracker()

    def track(self, clips: torch.Tensor) -> np.ndarray:
        """(b f 3 h w) clips in [0, 1] -> (b f n 2) their tracks from the grid on the first frame."""
        return clip_tracks(clips, self.image_size, self.tracker)

    def add(
        self,
        row: str,
        clips: torch.Tensor,
        true: np.ndarray,
        real: np.ndarray | None = None,
        decoded: np.ndarray | None = None,
    ) -> np.ndarray:
        """Score one row's clips; returns their tracks."""
        tracks = self.track(clips)
        refs = {"vs_true": true, "vs_real": real, "vs_codes": decoded}
        for ref, target in refs.items():
            if target is None:
                continue
            got = adherence(tracks, target, true, self.image_size)
            dest = self.scores.setdefault(row, {}).setdefault(ref, {m: [] for m in ADHERENCE_METRICS})
            for m in ADHERENCE_METRICS:
                dest[m] += got[m]
        return tracks

    def result(self, baseline: str = "text_only") -> dict:
        """Per row and reference, mean ± s.e.m. over clips with moving points; each row minus ``baseline``
        per reference, paired by clip."""
        out = {}
        for row, refs in self.scores.items():
            out[row] = {
                ref: {
                    **adherence_summary(vals),  # per clip, None where nothing moves (pairs runs)
                    "delta_auc_per_clip": [v if np.isfinite(v) else None for v in vals["delta_auc"]],
                }
                for ref, vals in refs.items()
            }
        base = self.scores.get(baseline, {})
        for row, refs in self.scores.items():
            if row == baseline or not base:
                continue
            for ref, mine in refs.items():
                theirs = base.get(ref)
                if theirs is None or len(mine["delta_auc"]) != len(theirs["delta_auc"]):
                    continue
                out[row].setdefault(f"minus_{baseline}", {})[ref] = adherence_summary(
                    {m: (np.asarray(mine[m]) - np.asarray(theirs[m])).tolist() for m in ADHERENCE_METRICS}
                )
        return out
