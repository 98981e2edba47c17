"""Track files in the reference layout, readable from the authors' preprocessing too:

    <tracks_root>/<suite>/<task>_demo/demo_<i>.hdf5
        root/<view>/tracks   (t h n 2) float32  (x, y) pixels
        root/<view>/vis      (t h n)   float32  1 = visible
        root.attrs           format_version, layout, tracker, grid_size, image_size, ... (ours only)

Two conventions share that layout (``layout``), and every read and write goes through
``decode_points`` / ``encode_points``:

- ``amplify_wm`` (ours): points in row-major grid order (point ``r * s + c``); pixel coordinates
  continuous with the image spanning [0, W] x [0, H] (pixel ``j`` covers [j, j + 1)).
- ``reference`` (the authors' files, recognised by having no ``format_version`` attribute; or
  ours exported with ``layout="reference"``): points in column-major grid order (point
  ``c * s + r``, their ``stack([yy, xx])``), and CoTracker's pixel convention without the
  half-pixel shift (pixel centres at integers), i.e. ``x_ref = x_ours - 0.5``.

Reading either gives the same internal tracks: normalised (row, col), row-major, our pixel
convention (``amplify_wm.tracks.grid``), so point ``k`` pairs with ``grid_points()[k]`` whatever
file it came from. Shape legend: t - frames, h - horizon, n - points.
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
LAYOUTS = ("amplify_wm", "reference")
REFERENCE_PIXEL_SHIFT = 0.5  # ours = reference + 0.5: the reference calls CoTracker without a half-pixel shift


def file_layout(attrs) -> str:
    """The layout of a track file from its root attributes: no ``format_version`` = the authors' file."""
    if "format_version" not in attrs:
        return "reference"
    layout = attrs.get("layout", "amplify_wm")
    layout = layout.decode() if isinstance(layout, bytes) else str(layout)
    if layout not in LAYOUTS:
        raise DataError(f"unknown track layout {layout!r}, expected one of {LAYOUTS}")
    return layout


def _grid_permutation(n: int) -> np.ndarray:
    """perm with ``row_major[k] = column_major[perm[k]]``; a transpose, so its own inverse."""
    side = int(round(np.sqrt(n)))
    if side * side != n:
        raise DataError(f"a reference-layout track file must hold a square grid of points, got {n}")
    return np.arange(n).reshape(side, side).T.ravel()


def decode_points(xy: np.ndarray, vis: np.ndarray | None, layout: str):
    """On-disk (… n 2) (x, y) pixels (+ (… n) vis) -> our (row, col) pixels, row-major (+ vis)."""
    rc = np.ascontiguousarray(xy[..., ::-1], dtype=np.float32)
    if layout == "reference":
        perm = _grid_permutation(xy.shape[-2])
        rc = rc[..., perm, :] + np.float32(REFERENCE_PIXEL_SHIFT)
        vis = vis[..., perm] if vis is not None else None
    return rc, vis


def encode_points(rc: np.ndarray, vis: np.ndarray, layout: str):
    """Our (… n 2) (row, col) pixels + (… n) vis -> on-disk (x, y) pixels + vis in ``layout``."""
    if layout not in LAYOUTS:
        raise ValueError(f"layout must be one of {LAYOUTS}, got {layout!r}")
    xy = np.ascontiguousarray(rc[..., ::-1], dtype=np.float32)
    if layout == "reference":
        perm = _grid_permutation(rc.shape[-2])
        xy = xy[..., perm, :] - np.float32(REFERENCE_PIXEL_SHIFT)
        vis = vis[..., perm]
    return xy, vis


def track_path(root: str | os.PathLike, ref: EpisodeRef) -> Path:
    return Path(root) / ref.suite / f"{ref.task}_demo" / f"demo_{ref.index}.hdf5"


def write_tracks(
    path: str | os.PathLike,
    views: dict[str, tuple[np.ndarray, np.ndarray]],  # view -> (tracks (t h n 2) (row, col) px, vis (t h n))
    attrs: dict,
    layout: str = "amplify_wm",
) -> None:
    """Write one demo's tracks atomically (temporary file, then rename), in ``layout``."""
    with atomic_h5(path) as f:
        root = f.create_group("root")
        for view, (rc, vis) in views.items():
            xy, vis = encode_points(rc, vis, layout)
            g = root.create_group(view)
            gz = dict(compression="gzip", compression_opts=4, shuffle=True)  # static points compress well
            g.create_dataset("tracks", data=xy, **gz)
            g.create_dataset("vis", data=vis.astype(np.float32), **gz)
        root.attrs["format_version"] = TRACK_FORMAT_VERSION
        root.attrs["layout"] = layout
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
        layout = file_layout(root.attrs)
        views = list(root.keys()) if views is None else list(views)
        out = {}
        for view in views:
            g = require(root, view, "tracked view")
            xy = read_array(g, "tracks")
            vis = read_array(g, "vis")
            if xy.ndim != 4 or xy.shape[-1] != 2 or vis.shape != xy.shape[:-1]:
                raise DataError(f"{path}: {view} tracks {xy.shape} / vis {vis.shape}, expected (t h n 2) / (t h n)")
            rc, vis = decode_points(xy, vis, layout)
            out[view] = (normalise(rc, size), vis > 0.5)
        return out
