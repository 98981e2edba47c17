"""``amplify-wm tracks``: re-seeded grid tracks for every demo of a dataset, resumable.

1. List the episodes of the source (Meta-World files, LIBERO files, a video folder).
2. Skip demos whose track file exists (files are written atomically, so existing = complete)
   after checking it was made with the same tracker settings.
3. Track the rest on ``workers`` processes, each with its own reader (HDF5 files kept open per
   worker) and tracker; write each demo's file atomically as soon as it is done.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import multiprocessing as mp
import os
import time
from pathlib import Path
from typing import Literal

import numpy as np
from tqdm import tqdm

from amplify_wm.config import save_config
from amplify_wm.data import keys
from amplify_wm.data.hdf5 import attr_str, remove_stale_partials
from amplify_wm.data.reader import DataError, EpisodeReader
from amplify_wm.data.sources import SOURCES, open_reader
from amplify_wm.tracks.base import Tracker
from amplify_wm.tracks.grid import grid_points, resample_horizon, unnormalise
from amplify_wm.tracks.io import read_track_attrs, track_path, write_tracks

log = logging.getLogger(__name__)

TRACKERS = ("sim", "opencv", "cotracker")


@dataclasses.dataclass
class OpenCVConfig:
    method: str = "dis"  # "dis" (dense DIS flow, default: measured more accurate and ~10x faster) or "lk"
    win_size: int = 15  # LK window (pixels)
    levels: int = 3  # LK pyramid levels
    fb_threshold: float = 1.0  # forward-backward error (px) above which a point counts as lost

    def __post_init__(self):
        if self.method not in ("dis", "lk"):
            raise ValueError(f"opencv.method must be 'dis' or 'lk', got {self.method!r}")


@dataclasses.dataclass
class CoTrackerConfig:
    checkpoint: str | None = None  # local CoTracker checkpoint (.pth); nothing is downloaded
    device: str = "cpu"
    batch_windows: int = 8  # windows tracked per forward pass


@dataclasses.dataclass
class TracksConfig:
    """``amplify-wm tracks``: keypoint tracks in the reference layout."""

    source: str = "metaworld"  # metaworld | libero | video
    data: str = "data/metaworld"  # the demo files / video folder
    out_dir: str = "data/tracks"  # <out_dir>/<suite>/<task>_demo/demo_<i>.hdf5
    suite: str | None = None  # suite folder name (default: "metaworld", or the data folder's name)
    # sim (ground truth from the state `data metaworld` / `data libero` record) | opencv | cotracker
    tracker: str = "sim"
    views: list[str] | None = None  # cameras to track (default: all)
    image_size: tuple[int, int] | None = None  # expected (H, W) of the frames; checked, or resized for video
    grid_size: int = 20  # s x s query grid, re-seeded at every frame (paper: 20)
    horizon: int = 16  # steps per track (paper: 16 = 0.8 s at 20 Hz)
    # Frames actually tracked when the data's frame rate differs (e.g. Bridge at 5 Hz: 4 frames),
    # resampled to `horizon` steps with a cubic spline (paper appendix "Preprocessing").
    source_horizon: int | None = None
    workers: int = 2
    overwrite: bool = False  # recompute track files that exist
    limit: int | None = None  # track only the first N demos (quick looks)
    # LIBERO only: how its upside-down frames are turned upright before tracking (recorded in the
    # files). flip_vertical is the true view and what the authors' preprocessing does; rotate180
    # (its mirror image, the convention of some LIBERO policy code) stays for data preprocessed that way.
    orientation: Literal["rotate180", "flip_vertical", "none"] = "flip_vertical"
    # How points are stored: amplify_wm (row-major grid, our pixel convention) or reference (the
    # authors' column-major grid and CoTracker pixel convention, for their code to read).
    layout: Literal["amplify_wm", "reference"] = "amplify_wm"
    opencv: OpenCVConfig = dataclasses.field(default_factory=OpenCVConfig)
    cotracker: CoTrackerConfig = dataclasses.field(default_factory=CoTrackerConfig)
    # Corpus scale: "k/n" tracks the demos k, k + n, k + 2n, ... of the sorted list (job arrays,
    # machines); null = the launcher's rank and world size (torchrun, accelerate launch), else all.
    # Each shard writes only its own demos' files; nothing coordinates them (``shard_of``).
    shard: str | None = None

    def __post_init__(self):
        if self.shard is not None:
            parse_shard(self.shard)
        if self.tracker not in TRACKERS:
            raise ValueError(f"tracker must be one of {TRACKERS}, got {self.tracker!r}")
        if self.source not in SOURCES:
            raise ValueError(f"source must be one of {SOURCES}, got {self.source!r}")
        if self.grid_size < 1 or self.horizon < 2:
            raise ValueError(f"need grid_size >= 1 and horizon >= 2, got {self.grid_size}, {self.horizon}")
        if self.source_horizon is not None and self.source_horizon < 2:
            raise ValueError(f"source_horizon must be >= 2, got {self.source_horizon}")
        if self.tracker == "sim" and self.source == "video":
            raise ValueError("the `sim` tracker needs simulator state: source metaworld or libero (demos we recorded)")


def parse_shard(text: str) -> tuple[int, int]:
    """``"k/n"`` -> (k, n) with 0 <= k < n; anything else is a ``ValueError`` naming the value."""
    try:
        k, n = (int(x) for x in str(text).split("/"))
    except ValueError:
        raise ValueError(f"shard must be 'k/n' (e.g. 0/4), got {text!r}") from None
    if n < 1 or not 0 <= k < n:
        raise ValueError(f"shard {text!r}: need 0 <= k < n")
    return k, n


def shard_of(cfg: TracksConfig) -> tuple[int, int]:
    """(this process's shard, number of shards): ``cfg.shard``, else torchrun's / accelerate's RANK
    and WORLD_SIZE (the processes of one launch), else (0, 1)."""
    if cfg.shard is not None:
        return parse_shard(cfg.shard)
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1:
        return int(os.environ.get("RANK", "0")), world
    return 0, 1


def make_reader(cfg: TracksConfig) -> EpisodeReader:
    extra = {"orientation": cfg.orientation} if cfg.source == "libero" else {}
    return open_reader(cfg.source, cfg.data, views=cfg.views, image_size=cfg.image_size, suite=cfg.suite, **extra)


def make_tracker(cfg: TracksConfig) -> Tracker:
    if cfg.tracker == "sim":
        from amplify_wm.tracks.sim import SimTracker

        return SimTracker()
    if cfg.tracker == "opencv":
        from amplify_wm.tracks.opencv import OpenCVTracker

        o = cfg.opencv
        return OpenCVTracker(o.method, win_size=o.win_size, levels=o.levels, fb_threshold=o.fb_threshold)
    from amplify_wm.tracks.cotracker import CoTrackerTracker

    c = cfg.cotracker
    return CoTrackerTracker(c.checkpoint, device=c.device, batch_windows=c.batch_windows)


def tracker_signature(cfg: TracksConfig) -> dict:
    """What a track file must have been made with to be reused."""
    sig = {
        "tracker": cfg.tracker,
        "grid_size": cfg.grid_size,
        "horizon": cfg.horizon,
        "source_horizon": cfg.source_horizon or cfg.horizon,
    }
    if cfg.tracker == "opencv":
        sig["opencv_method"] = cfg.opencv.method
    if cfg.source == "libero":
        sig["orientation"] = cfg.orientation
    if cfg.layout != "amplify_wm":
        sig["layout"] = cfg.layout
    return sig


def track_episode(episode: dict, tracker: Tracker, cfg: TracksConfig, views) -> dict:
    """view -> (tracks (t h n 2) (row, col) pixels, vis (t h n)), resampled to cfg.horizon."""
    out = {}
    for view in views:
        images = episode[keys.IMAGES][view]
        size = images.shape[1:3]
        queries = unnormalise(grid_points(cfg.grid_size), size)  # (n 2) pixels
        src_h = cfg.source_horizon or cfg.horizon
        rc, vis = tracker.track(episode, view, queries, src_h)
        if src_h != cfg.horizon:
            rc = resample_horizon(rc, cfg.horizon)
            pick = np.round(np.linspace(0, src_h - 1, cfg.horizon)).astype(int)
            vis = vis[:, pick]
        if not np.isfinite(rc).all():
            raise DataError(f"{episode[keys.EPISODE_ID].name}: tracker {tracker.name} produced non-finite tracks")
        out[view] = (rc, vis)
    return out


# ------------------------------------------------------------------------------ workers
_STATE: dict = {}


def _init_worker(cfg: TracksConfig) -> None:
    import torch

    torch.set_num_threads(1)
    _STATE["cfg"] = cfg
    _STATE["reader"] = make_reader(cfg)
    _STATE["tracker"] = make_tracker(cfg)


def _run_one(ref) -> str:
    cfg, reader, tracker = _STATE["cfg"], _STATE["reader"], _STATE["tracker"]
    if tracker.needs_sim:
        episode = reader.load(ref, with_sim=True)
    else:
        episode = reader.load(ref)
    views = list(episode[keys.IMAGES])
    result = track_episode(episode, tracker, cfg, views)
    size = next(iter(episode[keys.IMAGES].values())).shape[1:3]
    extra = {"orientation": cfg.orientation} if cfg.source == "libero" else {}
    write_tracks(
        track_path(cfg.out_dir, _suite_ref(ref, cfg)),
        result,
        {
            **tracker_signature(cfg),
            "signature": json.dumps(tracker_signature(cfg)),
            "image_size": list(size),
            "views": views,
            "fps": float(episode[keys.FPS]),
            "instruction": episode[keys.INSTRUCTION],
            "source": str(ref.path),
            **extra,
        },
        layout=cfg.layout,
    )
    return ref.name


def _suite_ref(ref, cfg: TracksConfig):
    return dataclasses.replace(ref, suite=cfg.suite) if cfg.suite else ref


def run_tracks(cfg: TracksConfig) -> dict:
    """Track every demo of ``cfg.data`` that has no track file yet; returns a small report."""
    # 1. Episodes and the tracker (built here once too, so a missing package fails before any work).
    reader = make_reader(cfg)
    make_tracker(cfg)
    refs = reader.refs()[: cfg.limit] if cfg.limit else reader.refs()
    reader.close()
    shard, shards = shard_of(cfg)
    refs = refs[shard::shards]  # every shard lists the same demos in the same order: no coordinator
    out = Path(cfg.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if shards == 1:
        remove_stale_partials(out)
    else:  # only this shard's own leftovers: another shard may be writing its files right now
        for ref in refs:
            path = track_path(cfg.out_dir, _suite_ref(ref, cfg))
            for stale in path.parent.glob(f".{path.name}.*.partial"):
                stale.unlink(missing_ok=True)

    # 2. Skip finished demos.
    todo, skipped, sig = [], 0, tracker_signature(cfg)
    for ref in refs:
        path = track_path(cfg.out_dir, _suite_ref(ref, cfg))
        if path.exists() and not cfg.overwrite:
            attrs = read_track_attrs(path)
            made = json.loads(attr_str(attrs.get("signature", "{}")))
            if made != sig:
                raise DataError(f"{path} exists but was made with {made}, not {sig}; pass --overwrite true")
            skipped += 1
            continue
        todo.append(ref)
    if skipped:
        log.info("skipping %d demo(s) already tracked", skipped)
    if shard == 0:  # one writer; the other shards' configs differ only in `shard`
        save_config(cfg, out / f"tracks_config_{cfg.tracker}.yaml")  # after the check: a refused run keeps the old one

    # 3. Track the rest.
    t0 = time.perf_counter()
    done = []
    with tqdm(total=len(todo), desc=f"tracks ({cfg.tracker})", unit="demo", dynamic_ncols=True) as bar:
        # the bar closes before any error is printed, so the error is the last line
        if cfg.workers <= 1 or len(todo) <= 1:
            _init_worker(cfg)
            for ref in todo:
                done.append(_run_one(ref))
                bar.update()
        else:
            ctx = mp.get_context("spawn")
            with ctx.Pool(min(cfg.workers, len(todo)), initializer=_init_worker, initargs=(cfg,)) as pool:
                for name in pool.imap_unordered(_run_one, todo):
                    done.append(name)
                    bar.update()
    return {
        "tracked": len(done),
        "skipped": skipped,
        "seconds": time.perf_counter() - t0,
        "out_dir": str(out),
        "shard": f"{shard}/{shards}",
    }
