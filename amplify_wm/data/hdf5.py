"""HDF5 helpers: clear errors for bad files and missing keys, atomic writes.

Demo files follow the LIBERO / robomimic layout::

    data/                       attrs: suite, task, instruction, fps, frame_stride, cameras,
                                       image_size, simulator versions, format_version
      demo_<i>/                 attrs: seed, success, num_samples
        obs/<camera>_rgb        (t H W 3) uint8, upright
        obs/proprio             (t d) float32
        actions                 (t a) float32
        sim/...                 simulator state for ground-truth tracks (``write_sim_group``)

The ``sim`` group (our recorders' files, Meta-World's and LIBERO's; shape legend: t - frames,
b - bodies, H W - image size)::

    sim/body_xpos               (t b 3) float64   world position of every body
    sim/body_xmat               (t b 3 3) float64 world rotation of every body
    sim/<camera>/depth          (t H W) float32   depth along the view axis (m), stored like the frames
    sim/<camera>/body_id        (t H W) int16     body seen at each pixel, -1 none, stored like the frames
    sim/<camera>/cam_pos        (t 3), cam_mat (t 3 3): the camera's world pose (columns: its x, y, z)
                                attrs fovy (degrees), flipped (the camera's up axis points down, so its
                                frames are stored rotated 180°: Meta-World's corner cameras)
"""

from __future__ import annotations

import contextlib
import os
import re
from collections.abc import Iterator
from pathlib import Path

import h5py
import numpy as np

from amplify_wm.config import atomic_path
from amplify_wm.data.reader import DataError

DEMO_FORMAT_VERSION = 1


def open_h5(path: str | os.PathLike, mode: str = "r") -> h5py.File:
    """Open an HDF5 file, turning h5py's low-level errors into a ``DataError`` naming the file."""
    path = Path(path)
    if mode == "r" and not path.is_file():
        raise DataError(f"HDF5 file not found: {path}")
    try:
        return h5py.File(path, mode)
    except OSError as err:
        raise DataError(f"cannot read HDF5 file {path} (truncated or not HDF5?): {err}") from err


def require(group: h5py.Group, key: str, what: str | None = None) -> h5py.Dataset | h5py.Group:
    """``group[key]`` or a ``DataError`` naming the file, the group and the missing key."""
    try:
        if key in group:
            return group[key]
    except (OSError, RuntimeError, KeyError) as err:  # corrupt object headers
        raise DataError(f"{group.file.filename}: cannot read '{group.name}/{key}': {err}") from err
    available = sorted(group.keys())
    raise DataError(
        f"{group.file.filename}: missing key '{key}' in '{group.name}'"
        + (f" ({what})" if what else "")
        + f"; available: {available}"
    )


def read_array(group: h5py.Group, key: str) -> np.ndarray:
    """Read a dataset fully, with a clear error on truncated data."""
    dset = require(group, key)
    if not isinstance(dset, h5py.Dataset):
        raise DataError(f"{group.file.filename}: '{dset.name}' is a group, expected a dataset")
    try:
        return dset[()]
    except (OSError, RuntimeError) as err:
        raise DataError(f"{group.file.filename}: cannot read '{dset.name}' (truncated file?): {err}") from err


_DEMO_RE = re.compile(r"^demo_(\d+)$")


def demo_keys(data: h5py.Group) -> list[str]:
    """``demo_<i>`` names of a ``data`` group in numeric order (demo_2 before demo_10)."""
    keys = [k for k in data.keys() if _DEMO_RE.match(k)]
    return sorted(keys, key=lambda k: int(_DEMO_RE.match(k).group(1)))


def attr_str(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


@contextlib.contextmanager
def atomic_h5(path: str | os.PathLike) -> Iterator[h5py.File]:
    """Write an HDF5 file under a temporary name and move it into place only when complete,
    so a killed run never leaves a half-written file under the final name."""
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        yield f


GZIP = dict(compression="gzip", compression_opts=4, shuffle=True)  # our writers' compression


def write_frames(obs: h5py.Group, frames: dict) -> None:
    """``obs/<camera>_rgb`` (t H W 3) uint8 per camera, one frame per chunk (frames are read one by one)."""
    for camera, video in frames.items():
        obs.create_dataset(f"{camera}_rgb", data=video, chunks=(1, *video.shape[1:]), **GZIP)


def write_sim_group(demo: h5py.Group, sim: dict) -> None:
    """``demo/sim`` from a recorder's ``{"body_xpos", "body_xmat", "cameras": {camera: {...}}}``."""
    group = demo.create_group("sim")
    group.create_dataset("body_xpos", data=sim["body_xpos"], **GZIP)
    group.create_dataset("body_xmat", data=sim["body_xmat"], **GZIP)
    for camera, cam in sim["cameras"].items():
        g = group.create_group(camera)
        g.create_dataset("depth", data=cam["depth"], **GZIP)
        g.create_dataset("body_id", data=cam["body_id"], **GZIP)
        g.create_dataset("cam_pos", data=cam["cam_pos"])
        g.create_dataset("cam_mat", data=cam["cam_mat"])
        g.attrs["fovy"] = cam["fovy"]
        g.attrs["flipped"] = cam["flipped"]


def read_sim_group(demo: h5py.Group, views, recorded_by: str) -> dict:
    """The ``sim`` group of one demo, for ``views``, as ``write_sim_group`` wrote it; a clear
    error when the demo has none (``recorded_by`` names the command that records it)."""
    if "sim" not in demo:
        raise DataError(
            f"{demo.file.filename}: '{demo.name}' has no 'sim' group: the `sim` tracker needs demos "
            f"recorded with simulator state ({recorded_by} with record_sim=true); use --tracker opencv "
            "or cotracker for data without it"
        )
    sim = demo["sim"]
    out = {"body_xpos": read_array(sim, "body_xpos"), "body_xmat": read_array(sim, "body_xmat"), "cameras": {}}
    for view in views:
        g = require(sim, view, "camera recorded without sim state")
        out["cameras"][view] = {
            "depth": read_array(g, "depth"),
            "body_id": read_array(g, "body_id"),
            "cam_pos": read_array(g, "cam_pos"),
            "cam_mat": read_array(g, "cam_mat"),
            "fovy": float(g.attrs["fovy"]),
            "flipped": bool(g.attrs["flipped"]),
        }
    return out


def remove_stale_partials(folder: str | os.PathLike) -> int:
    """Delete ``*.partial`` files a killed run left behind; returns how many."""
    count = 0
    for p in Path(folder).rglob("*.partial"):
        p.unlink(missing_ok=True)
        count += 1
    return count
