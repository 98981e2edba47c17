"""Score trackers against the simulator's ground truth with ``track_metrics``.

Shape legend: t - frames, h - horizon, n - points.
"""

from __future__ import annotations

import numpy as np

from amplify_wm.data.reader import DataError, EpisodeReader
from amplify_wm.metrics import moving_points, track_metrics
from amplify_wm.tracks.io import read_tracks, track_path


def tracker_report(
    reader: EpisodeReader,
    reference_root: str,
    candidate_roots: dict[str, str],
    image_size: tuple[int, int],
    refs=None,
) -> dict:
    """Metrics of each candidate and of zero motion against the reference (``sim``) tracks,
    pooled over every coordinate of every demo and view (the reference definitions), and over the
    moving points only (``moving_points``: the true track leaves its start by > 1 px), where zero
    motion cannot be right."""
    refs = reader.refs() if refs is None else refs
    gts, preds = [], {name: [] for name in [*candidate_roots, "zero_motion"]}
    for ref in refs:
        gt = read_tracks(track_path(reference_root, ref), views=reader.views, image_size=image_size)
        for name, root in candidate_roots.items():
            cand = read_tracks(track_path(root, ref), views=reader.views, image_size=image_size)
            for view in reader.views:
                if cand[view][0].shape != gt[view][0].shape:
                    raise DataError(
                        f"{ref.name} {view}: {name} tracks {cand[view][0].shape} vs sim {gt[view][0].shape}"
                    )
                preds[name].append(cand[view][0])
        for view in reader.views:
            tracks = gt[view][0]  # (t h n 2)
            gts.append(tracks)
            preds["zero_motion"].append(np.broadcast_to(tracks[:, :1], tracks.shape))
    gt_all = np.concatenate(gts)
    pred_all = {name: np.concatenate(p) for name, p in preds.items()}
    out = {name: track_metrics(p, gt_all, image_size=image_size) for name, p in pred_all.items()}
    moving = moving_points(gt_all, image_size)  # (t h n)
    report = {
        "reference": "sim",
        "demos": len(refs),
        "windows": int(gt_all.shape[0]),
        "metrics": out,
        "moving_fraction": float(moving[:, 0].mean()),
    }
    if moving.any():
        report["metrics_moving_points"] = {
            name: track_metrics(p, gt_all, image_size=image_size, valid=moving) for name, p in pred_all.items()
        }
    return report
