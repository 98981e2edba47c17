"""Training windows over episodes and their track files: the one loader every stage uses.

Shape legend: v - views, h - track horizon, n - points, H W - image size, d - proprio dim,
k - action chunk, a - action dim.

A sample is the window that starts at frame ``t`` of an episode:

- ``TRACKS``      (v h n 2) float32, normalised (row, col) in [-1, 1], from the track file
  (v = every camera of ``views``; 1 with ``view_samples``, where each camera's windows are
  separate single-view samples)
- ``VIS``         (v h n)   bool
- ``IMAGES``      (v H W 3) uint8, frame t of every view            (only if asked for)
- ``INSTRUCTION`` str                                                (only if asked for)
- ``PROPRIO``     (d)       float32, the robot state at frame t      (only if asked for)
- ``ACTIONS``     (k a)     float32, actions t .. t+k-1 (k = ``action_chunk``; steps past the
  episode's end are 0)                                              (only if asked for)
- ``ACTION_MASK`` (k)       bool, False for the steps past the episode's end (with ``ACTIONS``)

Nothing is loaded up front but an index of (episode, frame) pairs: each item reads one window
from HDF5, through file handles kept open per worker process (reopened after a fork), so
resident memory does not grow with the dataset (proprio and actions, a few floats per frame,
are read once per episode when asked for). Episodes, not windows, are split into train and
validation, so held-out windows come from held-out demonstrations; ``episodes_per_task`` then
keeps the first k training episodes of each task (few-shot).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
from pathlib import Path
from typing import Literal

import h5py
import numpy as np
import torch

from amplify_wm.data import keys
from amplify_wm.data.hdf5 import attr_str, open_h5, require
from amplify_wm.data.libero import ORIENTATIONS
from amplify_wm.data.reader import DataError, EpisodeRef
from amplify_wm.data.sources import SOURCES, open_reader
from amplify_wm.tracks.grid import normalise
from amplify_wm.tracks.io import decode_points, file_layout, track_path

log = logging.getLogger(__name__)

SPLITS = ("train", "val", "all")
# Points that leave the view are legitimately tracked off-image and clamped to the border (as
# the reference does); a coordinate more than one image size outside is a wrong layout or a
# wrong image size, not a track.
RANGE_MARGIN = 1.0  # in image sizes


@dataclasses.dataclass
class DataConfig:
    """Where the episodes and their tracks are, and which windows to use."""

    source: str = "metaworld"  # metaworld | libero | video
    data: str = "runs/main/data/metaworld"  # demo files / video folder
    tracks: str = "runs/main/tracks/sim"  # track root, <tracks>/<suite>/<task>_demo/demo_<i>.hdf5
    suite: str | None = None  # suite folder of the track files (default: the reader's)
    views: list[str] = dataclasses.field(default_factory=lambda: ["corner"])
    tasks: list[str] | None = (
        None  # tasks to use (Meta-World's or LIBERO's names; default: all files); a missing one is an error
    )
    image_size: tuple[int, int] = (128, 128)  # (H, W) the tracks and frames must have
    horizon: int = 16  # track steps per window (<= the stored horizon; paper: 16)
    val_fraction: float = 0.2  # share of each task's episodes held out (at least one if > 0)
    # LIBERO frames are stored upside down. auto = the orientation the track files were made on:
    # recorded in ours (rotate180 unless said otherwise), flip_vertical for the authors' files
    # (their preprocessing flips frames[:, ::-1] only). Other sources ignore it.
    orientation: Literal["auto", "rotate180", "flip_vertical", "none"] = "auto"
    # Each camera's episode as its own single-view sample: a sample is (episode, camera, frame)
    # and models take one view, so they work from whichever camera a user has. All cameras of
    # an episode stay in the same split.
    view_samples: bool = False
    # Few-shot: keep only the first k training episodes (by index) of every task (null = all).
    # The validation split is unchanged, so held-out scores stay comparable across k.
    episodes_per_task: int | None = None

    def __post_init__(self):
        if self.source not in SOURCES:
            raise ValueError(f"source must be one of {SOURCES}, got {self.source!r}")
        if not self.views:
            raise ValueError("views must name at least one camera")
        if self.horizon < 2:
            raise ValueError(f"horizon must be >= 2, got {self.horizon}")
        if not 0.0 <= self.val_fraction < 1.0:
            raise ValueError(f"val_fraction must be in [0, 1), got {self.val_fraction}")
        if len(set(self.views)) != len(self.views):
            raise ValueError(f"views has duplicates: {self.views}")
        if self.orientation not in ("auto",) + ORIENTATIONS:
            raise ValueError(f"orientation must be auto or one of {ORIENTATIONS}, got {self.orientation!r}")
        if self.episodes_per_task is not None and self.episodes_per_task < 1:
            raise ValueError(f"episodes_per_task must be >= 1 or null, got {self.episodes_per_task}")
        if self.tasks is not None and (not self.tasks or len(set(self.tasks)) != len(self.tasks)):
            raise ValueError(f"tasks must be null or a non-empty list without duplicates, got {self.tasks}")

    @property
    def sample_views(self) -> int:
        """Views in one sample: every camera, or one with ``view_samples``."""
        return 1 if self.view_samples else len(self.views)


def split_episodes(refs: list[EpisodeRef], split: str, val_fraction: float) -> list[EpisodeRef]:
    """Per task, the last ceil(val_fraction * n) episodes (by index) are validation; deterministic."""
    if split not in SPLITS:
        raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
    if split == "all":
        return list(refs)
    by_task: dict[tuple[str, str], list[EpisodeRef]] = {}
    for ref in refs:
        by_task.setdefault((ref.suite, ref.task), []).append(ref)
    out = []
    for task_refs in by_task.values():
        task_refs = sorted(task_refs, key=lambda r: r.index)
        n_val = min(math.ceil(val_fraction * len(task_refs)), len(task_refs) - 1) if val_fraction > 0 else 0
        out += task_refs[len(task_refs) - n_val :] if split == "val" else task_refs[: len(task_refs) - n_val]
    return out


def first_per_task(refs: list[EpisodeRef], k: int) -> list[EpisodeRef]:
    """The first ``k`` episodes (by index) of every task; a task with fewer is an error."""
    by_task: dict[tuple[str, str], list[EpisodeRef]] = {}
    for ref in refs:
        by_task.setdefault((ref.suite, ref.task), []).append(ref)
    short = {task: len(r) for (_, task), r in by_task.items() if len(r) < k}
    if short:
        raise DataError(f"episodes_per_task is {k}, but these tasks have fewer training episodes: {short}")
    return [ref for task_refs in by_task.values() for ref in sorted(task_refs, key=lambda r: r.index)[:k]]


class WindowDataset(torch.utils.data.Dataset):
    """Every (episode, start frame) window of a split; ``fields`` picks what an item holds.

    ``action_chunk``: actions per sample when ``ACTIONS`` is asked for (the inverse model's chunk).
    """

    def __init__(self, cfg: DataConfig, split: str = "train", fields=(keys.TRACKS, keys.VIS), action_chunk: int = 16):
        unknown = set(fields) - {keys.TRACKS, keys.VIS, keys.IMAGES, keys.INSTRUCTION, keys.PROPRIO, keys.ACTIONS}
        if unknown:
            raise ValueError(f"unknown dataset fields {sorted(unknown)}")
        if action_chunk < 1:
            raise ValueError(f"action_chunk must be >= 1, got {action_chunk}")
        self.cfg = cfg
        self.split = split
        self.fields = tuple(fields)
        self.views = tuple(cfg.views)
        self.action_chunk = action_chunk
        with open_reader(
            cfg.source, cfg.data, views=cfg.views, image_size=cfg.image_size, suite=cfg.suite, tasks=cfg.tasks
        ) as reader:
            self.refs = split_episodes(reader.refs(), split, cfg.val_fraction)
        if cfg.episodes_per_task is not None and split == "train":
            self.refs = first_per_task(self.refs, cfg.episodes_per_task)
        if not self.refs:
            raise DataError(f"split {split!r} of {cfg.data} has no episodes (val_fraction={cfg.val_fraction})")
        # 1. Index the windows from the track files' shapes (metadata only).
        self.track_files = [track_path(cfg.tracks, self._suite_ref(r)) for r in self.refs]
        missing = [p for p in self.track_files if not p.is_file()]
        if missing:
            raise DataError(
                f"{len(missing)} of {len(self.track_files)} episodes have no track file, e.g. {missing[0]}; "
                f"run `amplify-wm tracks --data {cfg.data} --out_dir {cfg.tracks}` first"
            )
        checked = [self._check_file(p) for p in self.track_files]
        lengths = [n for n, _, _ in checked]
        self.layouts = [layout for _, layout, _ in checked]  # per episode: how its file stores points
        # 2. Frames in the orientation the tracks were made on.
        self.orientation = self._orientation([o for _, _, o in checked])
        reader = self._open_reader()
        self._reader = reader if (keys.IMAGES in fields or keys.INSTRUCTION in fields) else None
        self.instructions = [reader.instruction(r) for r in self.refs] if keys.INSTRUCTION in fields else None
        # 3. Proprio and actions, read once per episode (a few floats per frame).
        self.proprio = self.actions = None
        if keys.PROPRIO in fields or keys.ACTIONS in fields:
            self.proprio, self.actions = self._low_dim(reader, lengths)
        if self._reader is None:
            reader.close()
        slots = range(len(self.views)) if cfg.view_samples else [0]
        self.index = np.concatenate(
            [
                np.stack([np.full(n, e), np.full(n, s), np.arange(n)], axis=1)
                for e, n in enumerate(lengths)
                for s in slots
            ]
        ).astype(np.int64)  # (windows 3): episode, camera slot (0 = all views unless view_samples), start frame
        self._handles: dict[int, h5py.File] = {}
        self._pid = os.getpid()

    def _low_dim(self, reader, lengths: list[int]) -> tuple[list[np.ndarray] | None, list[np.ndarray] | None]:
        """Per episode (t d) proprio and (t a) actions, checked: present, finite, one row per frame."""
        wanted = [k for k in (keys.PROPRIO, keys.ACTIONS) if k in self.fields]
        out: dict[str, list[np.ndarray]] = {k: [] for k in wanted}
        for ref, n in zip(self.refs, lengths):
            arrays = reader.low_dim(ref)
            where = f"{ref.path or self.cfg.data}: {ref.name}"
            for k in wanted:
                if k not in arrays:
                    raise DataError(
                        f"{where} has no {k}: training on {k} needs robot data, not action-free "
                        f"video (source {self.cfg.source!r})"
                    )
                arr = np.asarray(arrays[k], dtype=np.float32)
                if arr.ndim != 2 or arr.shape[0] != n:
                    raise DataError(
                        f"{where}: {k} have shape {arr.shape}, expected ({n}, dim): one row per tracked frame"
                    )
                if not np.isfinite(arr).all():
                    bad = np.argwhere(~np.isfinite(arr))[0].tolist()
                    raise DataError(
                        f"{where}: {k} hold {int((~np.isfinite(arr)).sum())} NaN/inf values "
                        f"(first at frame {bad[0]}, dim {bad[1]})"
                    )
                if out[k] and arr.shape[1] != out[k][0].shape[1]:
                    raise DataError(f"{where}: {k} have {arr.shape[1]} dims, other episodes {out[k][0].shape[1]}")
                out[k].append(arr)
        return out.get(keys.PROPRIO), out.get(keys.ACTIONS)

    def task(self, i: int) -> str:
        """The task of sample ``i``."""
        return self.refs[int(self.index[i, 0])].task

    def episode(self, i: int) -> int:
        """The episode (index into ``refs``) of sample ``i``: its cameras and frames share it."""
        return int(self.index[i, 0])

    def episode_windows(self, episode: int) -> np.ndarray:
        """Sample indices of every frame of ``episode`` (its first camera with ``view_samples``), in order."""
        return np.flatnonzero((self.index[:, 0] == episode) & (self.index[:, 1] == 0))

    def frames(self, episode: int, view: str, index) -> np.ndarray:
        """Frames ``index`` of one camera of ``episode``, (k H W 3) uint8, read on demand."""
        if self._reader is None:  # opened lazily: a tracks-only dataset needs no frames to train
            self._reader = self._open_reader()
        return self._reader.frames(self.refs[episode], view, index)

    def _open_reader(self):
        """The episode reader, with LIBERO frames in the orientation the tracks were made on."""
        c = self.cfg
        extra = {"orientation": self.orientation} if c.source == "libero" else {}
        return open_reader(
            c.source, c.data, views=c.views, image_size=c.image_size, suite=c.suite, tasks=c.tasks, **extra
        )

    def _suite_ref(self, ref: EpisodeRef) -> EpisodeRef:
        return dataclasses.replace(ref, suite=self.cfg.suite) if self.cfg.suite else ref

    def _orientation(self, made_on: list[str]) -> str:
        """The LIBERO frame orientation to read: the tracks' own, or the one asked for if it agrees."""
        if self.cfg.source != "libero":
            return "none"
        kinds = sorted(set(made_on))
        if len(kinds) > 1:
            raise DataError(
                f"the track files under {self.cfg.tracks} were made on frames of different "
                f"orientations {kinds}; retrack them with one"
            )
        if self.cfg.orientation == "auto":
            return kinds[0]
        if self.cfg.orientation != kinds[0]:
            raise DataError(
                f"the tracks under {self.cfg.tracks} were made on {kinds[0]} frames, but "
                f"data.orientation is {self.cfg.orientation}: frames and tracks would not line up "
                "(use orientation auto)"
            )
        return kinds[0]

    def _check_file(self, path: Path) -> tuple[int, str, str]:
        """(frames, layout, frame orientation the tracks were made on) of one track file, checked."""
        with open_h5(path) as f:
            root = require(f, "root", "track file in the reference layout")
            layout = file_layout(root.attrs)
            if "orientation" in root.attrs:  # ours record it (LIBERO)
                made_on = attr_str(root.attrs["orientation"])
            elif "format_version" not in root.attrs:  # the authors' preprocessing flips frames[:, ::-1]
                made_on = "flip_vertical"
            else:  # ours from before the orientation was recorded
                made_on = "rotate180"
            size = root.attrs.get("image_size")
            if size is not None and tuple(int(x) for x in size) != tuple(self.cfg.image_size):
                raise DataError(
                    f"{path}: tracks were made at image size {tuple(size)}, "
                    f"the config expects {tuple(self.cfg.image_size)}"
                )
            n = None
            for view in self.views:
                g = require(root, view, f"tracked view (config views: {list(self.views)})")
                shape = require(g, "tracks").shape
                if len(shape) != 4 or shape[-1] != 2 or require(g, "vis").shape != shape[:-1]:
                    raise DataError(f"{path}: {view}/tracks has shape {shape}, expected (t h n 2) with vis (t h n)")
                if shape[1] < self.cfg.horizon:
                    raise DataError(f"{path}: tracks have horizon {shape[1]}, the config asks for {self.cfg.horizon}")
                if n is not None and shape[0] != n:
                    raise DataError(f"{path}: views disagree on the number of frames ({n} vs {shape[0]})")
                n = shape[0]
            return n, layout, made_on

    def _file(self, episode: int) -> h5py.File:
        if os.getpid() != self._pid:  # a forked worker must not share HDF5 handles
            self._handles, self._pid = {}, os.getpid()
        f = self._handles.get(episode)
        if f is None:
            f = self._handles[episode] = open_h5(self.track_files[episode])
        return f

    def __len__(self) -> int:
        return len(self.index)

    def sample_views(self, i: int) -> tuple[str, ...]:
        """The cameras of sample ``i``: all views, or its own one with ``view_samples``."""
        slot = int(self.index[i, 1])
        return (self.views[slot],) if self.cfg.view_samples else self.views

    def __getitem__(self, i: int) -> dict:
        episode, _, t = (int(x) for x in self.index[i])
        views = self.sample_views(i)
        root = self._file(episode)["root"]
        path, h = self.track_files[episode], self.cfg.horizon
        out = {}
        if keys.TRACKS in self.fields or keys.VIS in self.fields:
            rc, vis = [], []
            for view in views:
                try:
                    xy = root[view]["tracks"][t, :h]  # (h n 2) (x, y) pixels, in the file's layout
                    v = root[view]["vis"][t, :h] > 0.5
                except (OSError, RuntimeError) as err:
                    raise DataError(f"{path}: cannot read {view} window {t} (truncated file?): {err}") from err
                rc_px, v = decode_points(xy, v, self.layouts[episode])  # ours: row-major, our pixel convention
                vis.append(v)
                rc.append(self._normalise(rc_px, path, view, t))
            out[keys.TRACKS] = torch.from_numpy(np.stack(rc))  # (v h n 2)
            if keys.VIS in self.fields:
                out[keys.VIS] = torch.from_numpy(np.stack(vis))  # (v h n)
        if keys.IMAGES in self.fields:
            ref = self.refs[episode]
            out[keys.IMAGES] = torch.from_numpy(np.stack([self._reader.frames(ref, v, t) for v in views]))
        if keys.INSTRUCTION in self.fields:
            out[keys.INSTRUCTION] = self.instructions[episode]
        if keys.PROPRIO in self.fields:
            out[keys.PROPRIO] = torch.from_numpy(self.proprio[episode][t])  # (d)
        if keys.ACTIONS in self.fields:
            actions = self.actions[episode][t : t + self.action_chunk]  # (<=k a): the chunk may run past the end
            k, valid = self.action_chunk, len(actions)
            padded = np.zeros((k, actions.shape[1]), dtype=np.float32)
            padded[:valid] = actions
            out[keys.ACTIONS] = torch.from_numpy(padded)  # (k a)
            out[keys.ACTION_MASK] = torch.arange(k) < valid  # (k)
        return out

    def _normalise(self, rc_px: np.ndarray, path: Path, view: str, t: int) -> np.ndarray:
        """(h n 2) (row, col) pixels -> normalised and clamped, refusing NaNs and impossible values."""
        if not np.isfinite(rc_px).all():
            raise DataError(
                f"{path}: {view} tracks of window {t} hold {int((~np.isfinite(rc_px)).sum())} NaN/inf values"
            )
        size = np.asarray(self.cfg.image_size, dtype=np.float32)
        off = (rc_px < -RANGE_MARGIN * size) | (rc_px > (1 + RANGE_MARGIN) * size)
        if off.any():
            raise DataError(
                f"{path}: {view} tracks of window {t} have {int(off.sum())} coordinates far outside the "
                f"{tuple(self.cfg.image_size)} image (e.g. {rc_px[off][:3].tolist()} px): wrong image_size, or not "
                "(x, y) pixels?"
            )
        return normalise(rc_px, self.cfg.image_size)

    def close(self) -> None:
        for f in self._handles.values():
            f.close()
        self._handles = {}
        if self._reader is not None:
            self._reader.close()

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_handles"] = {}  # open HDF5 handles never travel to a worker
        return state
