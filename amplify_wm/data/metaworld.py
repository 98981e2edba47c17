"""Reader for the Meta-World demo files written by ``amplify-wm data metaworld``.

Shape legend: t - frames, H, W - image size, b - bodies.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from amplify_wm.data import keys
from amplify_wm.data.hdf5 import attr_str, demo_keys, open_h5, read_array, read_sim_group, require
from amplify_wm.data.reader import DataError, EpisodeReader, EpisodeRef

SIM = keys.SIM  # extra episode key when loaded with ``with_sim=True``


class MetaWorldReader(EpisodeReader):
    """Episodes of ``<root>/<task>.hdf5`` files (or one such file).

    ``views``: cameras to load (default: all recorded). ``image_size``: when given, files whose
    frames have another size are rejected. HDF5 files are opened lazily and kept open per process.
    """

    def __init__(self, root: str | os.PathLike, views=None, image_size=None, tasks=None):
        root = Path(root)
        if root.is_file():
            self.files = [root]
        elif root.is_dir():
            self.files = sorted(p for p in root.glob("*.hdf5"))
        else:
            raise DataError(f"Meta-World data not found: {root}")
        if tasks is not None:
            by_task = {p.stem: p for p in self.files}
            missing = [t for t in tasks if t not in by_task]
            if missing:
                raise DataError(f"no demo file for task(s) {missing} under {root}; found {sorted(by_task)}")
            self.files = [by_task[t] for t in tasks]
        if not self.files:
            raise DataError(f"no <task>.hdf5 files under {root}")
        self.image_size = tuple(image_size) if image_size is not None else None
        self._handles: dict[Path, h5py.File] = {}
        self._pid = os.getpid()
        self._refs: list[EpisodeRef] | None = None
        cams = None
        for path in self.files:
            data = self._data(path)
            file_cams = tuple(attr_str(c) for c in data.attrs.get("cameras", ()))
            cams = file_cams if cams is None else tuple(c for c in cams if c in file_cams)
        if views is None:
            self.views = cams
        else:
            unknown = [v for v in views if v not in cams]
            if unknown:
                raise DataError(f"unknown camera(s) {unknown}; the files under {root} hold {list(cams)}")
            self.views = tuple(views)

    # ------------------------------------------------------------------ files
    def _file(self, path: Path) -> h5py.File:
        if os.getpid() != self._pid:  # forked into a worker: never share handles across processes
            self._handles, self._pid = {}, os.getpid()
        f = self._handles.get(path)
        if f is None:
            f = self._handles[path] = open_h5(path)
        return f

    def _data(self, path: Path) -> h5py.Group:
        return require(self._file(path), "data")

    def close(self) -> None:
        for f in self._handles.values():
            f.close()
        self._handles = {}

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_handles"] = {}  # open HDF5 handles never travel to another process
        return state

    # ------------------------------------------------------------------ interface
    def refs(self) -> list[EpisodeRef]:
        if self._refs is None:
            refs = []
            for path in self.files:
                data = self._data(path)
                task = attr_str(data.attrs.get("task", path.stem))
                for k in demo_keys(data):
                    refs.append(EpisodeRef("metaworld", task, int(k.split("_")[1]), str(path)))
            self._refs = refs
        return self._refs

    def _demo(self, ref: EpisodeRef) -> h5py.Group:
        return require(self._data(Path(ref.path)), f"demo_{ref.index}")

    def attrs(self, ref: EpisodeRef) -> dict[str, Any]:
        data = self._data(Path(ref.path))
        demo = self._demo(ref)
        return {**{k: data.attrs[k] for k in data.attrs}, **{k: demo.attrs[k] for k in demo.attrs}}

    def _rgb(self, ref: EpisodeRef, view: str) -> h5py.Dataset:
        if view not in self.views:
            raise DataError(f"unknown camera {view!r}; this reader has {list(self.views)}")
        dset = require(require(self._demo(ref), "obs"), f"{view}_rgb")
        if dset.dtype != np.uint8 or dset.ndim != 4 or dset.shape[-1] != 3:
            raise DataError(f"{ref.path}: {dset.name} has {dset.dtype} {dset.shape}, expected uint8 (t H W 3)")
        if self.image_size is not None and tuple(dset.shape[1:3]) != self.image_size:
            raise DataError(
                f"{ref.path}: {view} frames are {tuple(dset.shape[1:3])}, but the config expects "
                f"image_size {self.image_size}"
            )
        return dset

    def frames(self, ref: EpisodeRef, view: str, index) -> np.ndarray:
        dset = self._rgb(ref, view)
        try:
            return dset[index]
        except (OSError, RuntimeError) as err:
            raise DataError(f"{ref.path}: cannot read '{dset.name}' (truncated file?): {err}") from err

    def instruction(self, ref: EpisodeRef) -> str:
        return attr_str(self._data(Path(ref.path)).attrs.get("instruction", ref.task.replace("-", " ")))

    def low_dim(self, ref: EpisodeRef) -> dict[str, Any]:
        """Proprio and actions only (no frames); a demo without one of them simply lacks its key."""
        demo = self._demo(ref)
        out = {}
        if "proprio" in require(demo, "obs"):
            out[keys.PROPRIO] = read_array(demo["obs"], "proprio").astype(np.float32)
        if "actions" in demo:
            out[keys.ACTIONS] = read_array(demo, "actions").astype(np.float32)
        return out

    def load(self, ref: EpisodeRef, with_sim: bool = False) -> dict[str, Any]:
        data = self._data(Path(ref.path))
        demo = self._demo(ref)
        obs = require(demo, "obs")
        images = {view: self.frames(ref, view, ()) for view in self.views}  # () reads all frames, checked
        ep = {
            keys.IMAGES: images,
            keys.PROPRIO: read_array(obs, "proprio").astype(np.float32),
            keys.ACTIONS: read_array(demo, "actions").astype(np.float32),
            keys.INSTRUCTION: attr_str(data.attrs.get("instruction", ref.task.replace("-", " "))),
            keys.FPS: float(data.attrs.get("fps", 20.0)),
            keys.EPISODE_ID: ref,
        }
        if with_sim:
            ep[SIM] = self.load_sim(ref)
        return ep

    def load_sim(self, ref: EpisodeRef) -> dict[str, Any]:
        """Ground-truth simulator state of one demo (``amplify_wm.data.hdf5.write_sim_group``);
        per camera ``flip_rows`` / ``flip_cols`` map the true view's pixels to the stored frames'."""
        sim = read_sim_group(self._demo(ref), self.views, "amplify-wm data metaworld")
        for cam in sim["cameras"].values():
            cam["flip_rows"] = cam["flip_cols"] = cam["flipped"]  # rotated 180°
        return sim
