"""``amplify-wm viz tracks``: a GIF / MP4 of one demo with its tracks drawn as in the paper."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from amplify_wm.data import keys
from amplify_wm.data.reader import DataError
from amplify_wm.data.sources import SOURCES, open_reader
from amplify_wm.tracks.io import read_tracks, track_path
from amplify_wm.tracks.viz import VIDEO_SUFFIXES, render_track_video


@dataclasses.dataclass
class VizTracksConfig:
    source: str = "metaworld"  # metaworld | libero | video
    data: str = "data/metaworld"
    tracks: list[str] = dataclasses.field(default_factory=lambda: ["data/tracks"])  # one or more track roots (panels)
    labels: list[str] | None = None  # panel labels (default: folder names)
    task: str | None = None  # default: the first task
    demo: int = 0
    view: str | None = None  # default: the first view
    out: str = "outputs/tracks.gif"  # .gif, .mp4 (mp4v) or .webm (VP8, plays in browsers)
    fps: float = 8.0
    scale: int = 3  # upsampling of the 128 px frames
    hide_static: bool = False  # hide points that move less than static_threshold_px
    static_threshold_px: float = 1.0

    def __post_init__(self):
        if self.source not in SOURCES:
            raise ValueError(f"source must be one of {SOURCES}, got {self.source!r}")
        if not self.tracks:
            raise ValueError("tracks must name at least one track root")
        if self.labels is not None and len(self.labels) != len(self.tracks):
            raise ValueError(f"labels ({len(self.labels)}) must match tracks ({len(self.tracks)})")
        if Path(self.out).suffix.lower() not in VIDEO_SUFFIXES:
            raise ValueError(f"out must end in one of {VIDEO_SUFFIXES}, got {self.out!r}")


def _tracked_size(root: str, ref) -> tuple[int, int] | None:
    """The frame size a demo's tracks were made at, as its track file records it (None if it does not)."""
    from amplify_wm.data.hdf5 import open_h5

    path = track_path(root, ref)
    if not Path(path).is_file():
        return None  # read_tracks names the missing file
    with open_h5(path) as f:
        size = f["root"].attrs.get("image_size") if "root" in f else None
    return None if size is None else tuple(int(x) for x in size)


def visualize_tracks(cfg: VizTracksConfig) -> Path:
    reader = open_reader(cfg.source, cfg.data)
    refs = reader.refs()
    task = cfg.task or refs[0].task
    match = [r for r in refs if r.task == task and r.index == cfg.demo]
    if not match:
        raise DataError(f"no demo {cfg.demo} of task {task!r} in {cfg.data}; tasks: {sorted({r.task for r in refs})}")
    ref = match[0]
    view = cfg.view or reader.views[0]
    if view not in reader.views:
        raise DataError(f"unknown view {view!r}; available: {list(reader.views)}")
    tracked = _tracked_size(cfg.tracks[0], ref)
    if cfg.source == "video" and tracked is not None:  # the frames resized as the tracker resized them
        reader = open_reader(cfg.source, cfg.data, image_size=tracked)
    episode = reader.load(ref)
    images = episode[keys.IMAGES][view]
    size = images.shape[1:3]
    labels = cfg.labels or [Path(t).name for t in cfg.tracks]
    panels = {}
    for label, root in zip(labels, cfg.tracks):
        tracks = read_tracks(track_path(root, ref), views=[view], image_size=size)
        panels[label] = tracks[view]
    first_label = labels[0]
    first_tracks, first_vis = panels.pop(first_label)
    return render_track_video(
        images,
        first_tracks,
        cfg.out,
        vis=first_vis,
        fps=cfg.fps,
        hide_static=cfg.hide_static,
        scale=cfg.scale,
        side_by_side=panels or None,
        label=first_label,
        static_threshold_px=cfg.static_threshold_px,
    )
