"""Track files in the reference layout, readable from the authors' preprocessing too:

    <tracks_root>/<suite>/<task>_demo/demo_<i>.hdf5
        root/<view>/tracks   (t h n 2) float32  (x, y) pixels
        root/<view>/vis      (t h n)   float32  1 = visible
        root.attrs           tracker, grid_size, horizon, image_size, ... (ours only)

Internally tracks are normalised (row, col) (``amplify_wm.tracks.grid``).
Shape legend: t - frames, h - horizon, n - points.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from amplify_wm.data.hdf5 import atomic_h5, open_h5, read_array, require
from amplify_wm.data.reader import DataError, EpisodeRef
from amplify_wm.tracks.grid import normalise

TRACK_FORMAT_VERSION = 1


def track_path(root: str | os.PathLike, ref: EpisodeRef) -> Path:
    return Path(root) / ref.suite / f"{ref.task}_demo" / f"demo_{ref.index}.hdf5"


def write_tracks(
    path: str | os.PathLike,
    views: dict[str, tuple[np.ndarray, np.ndarray]],  # view -> (tracks (t h n 2) (row, col) px, vis (t h n))
    attrs: dict,
) -> None:
    """Write one demo's tracks atomically (temporary file, then rename)."""
    with atomic_h5(path) as f:
        root = f.create_group("root")
        for view, (rc, vis) in views.items():
            g = root.create_group(view)
            gz = dict(compression="gzip", compression_opts=4, shuffle=True)  # static points compress well
            g.create_dataset("tracks", data=np.ascontiguousarray(rc[..., ::-1], dtype=np.float32), **gz)
            g.create_dataset("vis", data=vis.astype(np.float32), **gz)
        root.attrs["format_version"] = TRACK_FORMAT_VERSION
        for k, v in attrs.items():
            root.attrs[k] = json.dumps(v) if isinstance(v, dict) else v


def read_track_attrs(path: str | os.PathLike) -> dict:
    with open_h5(path) as f:
        root = require(f, "root")
        return {k: root.attrs[k] for k in root.attrs}


def read_tracks(
    path: str | os.PathLike, views=None, image_size: tuple[int, int] | None = None
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """view -> (tracks (t h n 2) normalised (row, col), vis (t h n) bool).

    ``image_size`` is needed for files without our attributes (the authors' files: 128 x 128).
    """
    with open_h5(path) as f:
        root = require(f, "root", "track file in the reference layout")
        if "image_size" in root.attrs:
            size = tuple(int(x) for x in root.attrs["image_size"])
            if image_size is not None and tuple(image_size) != size:
                raise DataError(f"{path}: tracks were made at image size {size}, expected {tuple(image_size)}")
        elif image_size is not None:
            size = tuple(image_size)
        else:
            raise DataError(f"{path}: no image_size attribute; pass image_size (the reference files use 128x128)")
        views = list(root.keys()) if views is None else list(views)
        out = {}
        for view in views:
            g = require(root, view, "tracked view")
            xy = read_array(g, "tracks")
            vis = read_array(g, "vis")
            if xy.ndim != 4 or xy.shape[-1] != 2 or vis.shape != xy.shape[:-1]:
                raise DataError(f"{path}: {view} tracks {xy.shape} / vis {vis.shape}, expected (t h n 2) / (t h n)")
            out[view] = (xy_to_norm(xy, size), vis > 0.5)
        return out


def xy_to_norm(xy: np.ndarray, size) -> np.ndarray:
    return normalise(np.ascontiguousarray(xy[..., ::-1], dtype=np.float32), size)
