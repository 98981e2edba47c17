"""Draw point tracks on frames and write them as GIF / MP4, in the style of the AMPLIFY figures:
each grid point's future trajectory as a red polyline that fades with time, its current
position (t = 0 of the window) as a yellow dot.

Shape legend: t - frames, h - track horizon (index 0 = the frame the grid is seeded at),
n - points, H W - image size, p - panels.

Tracks are normalised (row, col) in [-1, 1] of an ``image_size`` image (``tracks.grid``); a
continuous pixel position p lies in pixel floor(p), whose centre OpenCV draws at p - 0.5.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from amplify_wm.data import keys
from amplify_wm.tracks.grid import unnormalise

if TYPE_CHECKING:
    from amplify_wm.data.dataset import WindowDataset

logger = logging.getLogger(__name__)

TRACK_RGB = (255, 0, 0)  # red trajectories
POINT_RGB = (255, 255, 0)  # yellow current points
LABEL_RGB = (255, 255, 255)
GAP_RGB = (40, 40, 40)  # separator between side-by-side panels
FADE_MIN_ALPHA = 0.3  # opacity of the last trajectory segment (first one is opaque)
HIDDEN_ALPHA = 0.35  # opacity factor for occluded (vis False) points
_SHIFT = 4  # OpenCV fixed-point bits: draw at 1/16 px precision
VIDEO_SUFFIXES = (".gif", ".mp4", ".webm")
# OpenCV's pip wheel cannot write H.264; its .mp4 is MPEG-4 Part 2, which browsers do not play
# (amplify_wm.report): .webm (VP8) plays in browsers, .mp4 in desktop players.
FOURCC = {".mp4": "mp4v", ".webm": "VP80"}


def _check_tracks(tracks: np.ndarray, vis: np.ndarray | None, lead: str) -> None:
    """``tracks`` (lead h n 2) float finite, ``vis`` (lead h n) bool."""
    ndim = len(lead.split()) + 3
    if tracks.ndim != ndim or tracks.shape[-1] != 2:
        raise ValueError(f"tracks must have shape ({lead} h n 2) (row, col), got {tracks.shape}")
    if not np.issubdtype(tracks.dtype, np.floating):
        raise ValueError(f"tracks must be floating point, got dtype {tracks.dtype}")
    if not np.isfinite(tracks).all():
        raise ValueError(f"tracks hold NaN/inf values (shape {tracks.shape})")
    if vis is not None and (vis.shape != tracks.shape[:-1] or vis.dtype != np.bool_):
        raise ValueError(
            f"vis must be bool of shape {tracks.shape[:-1]} (tracks without the last dim), got {vis.dtype} {vis.shape}"
        )


def _check_frames(images: np.ndarray, name: str, lead: str) -> None:
    ndim = len(lead.split()) + 3
    if images.ndim != ndim or images.shape[-1] != 3 or images.dtype != np.uint8:
        raise ValueError(f"{name} must be ({lead} H W 3) uint8 RGB, got shape {images.shape} dtype {images.dtype}")


def _to_cv(points_px: np.ndarray) -> np.ndarray:
    """(… 2) continuous (row, col) pixels -> (… 2) int32 fixed-point OpenCV (x, y)."""
    xy = points_px[..., ::-1] - 0.5  # pixel (i, j) spans [j, j+1): its centre is j + 0.5
    return np.round(xy * (1 << _SHIFT)).astype(np.int32)


def _blend(canvas: np.ndarray, mask: np.ndarray, rgb: tuple[int, int, int], alpha: float) -> None:
    """canvas (H W 3) float32, mask (H W) uint8: paint ``rgb`` at opacity ``alpha`` where mask."""
    idx = np.flatnonzero(mask)  # the painted pixels, as rows of the (H*W 3) view
    if idx.size:
        flat = canvas.reshape(-1, 3)
        flat[idx] = (1 - alpha) * flat[idx] + alpha * np.asarray(rgb, np.float32)


def draw_tracks(
    frame: np.ndarray,  # (H W 3) uint8 RGB
    tracks: np.ndarray,  # (h n 2) normalised (row, col), seeded at this frame
    vis: np.ndarray | None = None,  # (h n) bool; default all visible
    image_size: tuple[int, int] | None = None,
    hide_static: bool = False,
    static_threshold_px: float = 1.0,
    scale: int = 1,
) -> np.ndarray:  # (H*scale W*scale 3) uint8
    """Draw one re-seeded grid's tracks on its frame.

    Args:
        image_size: (H, W) the tracks are normalised against; default the frame's size.
        hide_static: skip points whose largest distance from their t = 0 position over the
            horizon is below ``static_threshold_px`` (pixels of ``image_size``).
        scale: integer nearest-neighbour upsampling of the frame before drawing, so a 128 px
            frame gives a legible figure.

    Occluded steps (vis False) are drawn at reduced opacity, a point occluded at t = 0 as a
    dim dot.
    """
    # 1. Check inputs.
    _check_frames(frame, "frame", "")
    tracks = np.asarray(tracks)
    vis = None if vis is None else np.asarray(vis)
    _check_tracks(tracks, vis, "")
    if int(scale) != scale or scale < 1:
        raise ValueError(f"scale must be a positive integer, got {scale}")
    scale = int(scale)
    height, width = frame.shape[:2]
    image_size = (height, width) if image_size is None else tuple(image_size)
    if len(image_size) != 2 or min(image_size) <= 0:
        raise ValueError(f"image_size must be (H, W) with positive sizes, got {image_size}")
    horizon, num_points = tracks.shape[:2]
    if vis is None:
        vis = np.ones((horizon, num_points), dtype=bool)

    # 2. Points to draw, in pixels of the image the tracks were computed on.
    px = unnormalise(tracks.astype(np.float32), image_size).astype(np.float64)  # (h n 2)
    keep = np.ones(num_points, dtype=bool)
    if hide_static:
        displacement = np.linalg.norm(px - px[:1], axis=-1).max(axis=0)  # (n)
        keep = displacement >= static_threshold_px
    out_h, out_w = height * scale, width * scale
    px = px * (np.array([out_h / image_size[0], out_w / image_size[1]]))  # canvas pixels
    pts = _to_cv(px)  # (h n 2)

    # 3. Upsample (nearest) and paint trajectories, far future first so near segments are on top.
    canvas = np.repeat(np.repeat(frame, scale, axis=0), scale, axis=1).astype(np.float32)
    _paint_segments(canvas, pts, vis, keep, max(1, round(scale * 2 / 3)))  # 2 px lines at the default scale 3
    # 4. Current points on top.
    _paint_points(canvas, pts[0], vis[0], keep, max(1, scale - 1) << _SHIFT)
    return np.clip(np.round(canvas), 0, 255).astype(np.uint8)


def _paint_segments(canvas: np.ndarray, pts: np.ndarray, vis: np.ndarray, keep: np.ndarray, thickness: int) -> None:
    """Each kept point's trajectory (``pts`` (h n 2) canvas pixels, fixed point) on ``canvas``, segment k
    joining steps k and k + 1, fading with k; occluded segments at reduced opacity."""
    horizon = pts.shape[0]
    for k in range(horizon - 2, -1, -1):  # far future first, so near segments are on top
        alpha = 1.0 - (1.0 - FADE_MIN_ALPHA) * k / max(1, horizon - 2)
        seg_vis = vis[k] & vis[k + 1]
        for group, group_alpha in ((keep & seg_vis, alpha), (keep & ~seg_vis, alpha * HIDDEN_ALPHA)):
            if not group.any():
                continue
            mask = np.zeros(canvas.shape[:2], dtype=np.uint8)
            lines = np.ascontiguousarray(np.stack([pts[k, group], pts[k + 1, group]], axis=1))  # (m 2 2)
            cv2.polylines(mask, lines, False, 255, thickness, cv2.LINE_8, _SHIFT)
            _blend(canvas, mask, TRACK_RGB, group_alpha)


def _paint_points(canvas: np.ndarray, pts: np.ndarray, vis: np.ndarray, keep: np.ndarray, radius: int) -> None:
    """The kept points' current positions (``pts`` (n 2)) as dots; occluded ones dim."""
    for group, group_alpha in ((keep & vis, 1.0), (keep & ~vis, HIDDEN_ALPHA)):
        if not group.any():
            continue
        mask = np.zeros(canvas.shape[:2], dtype=np.uint8)
        for i in np.flatnonzero(group):
            cv2.circle(mask, tuple(int(v) for v in pts[i]), radius, 255, -1, cv2.LINE_8, _SHIFT)
        _blend(canvas, mask, POINT_RGB, group_alpha)


def _label(panel: np.ndarray, text: str, scale: int) -> None:
    """Write ``text`` in the top-left corner of ``panel`` (H W 3) uint8, in place."""
    font_scale = 0.3 * scale
    thick = max(1, scale // 2)
    org = (3 * scale, 10 * scale)
    cv2.putText(panel, text, org, cv2.FONT_HERSHEY_SIMPLEX, font_scale, (0, 0, 0), thick + 2)
    cv2.putText(panel, text, org, cv2.FONT_HERSHEY_SIMPLEX, font_scale, LABEL_RGB, thick)


def render_track_frames(
    images: np.ndarray,  # (t H W 3) uint8
    tracks: np.ndarray | None,  # (t h n 2) normalised (row, col), grid re-seeded at every frame
    vis: np.ndarray | None = None,  # (t h n) bool
    *,
    hide_static: bool = False,
    scale: int = 3,
    side_by_side: Mapping[str, np.ndarray | tuple[np.ndarray, np.ndarray | None]] | None = None,
    label: str | None = None,
    image_size: tuple[int, int] | None = None,
    static_threshold_px: float = 1.0,
) -> np.ndarray:  # (t H*scale W' 3) uint8, W' = p panels side by side
    """Frames with tracks drawn, one panel per track set.

    ``tracks`` is the first panel (labelled ``label`` when given, or "tracks" when there are
    side panels); ``side_by_side`` maps a label to more track sets (t h n 2), or to
    ``(tracks, vis)`` pairs, drawn on the same images next to it. ``tracks=None`` with
    ``side_by_side`` shows only the side panels.
    """
    # 1. Collect the panels.
    _check_frames(images, "images", "t")
    panels: list[tuple[str | None, np.ndarray, np.ndarray | None]] = []
    if tracks is not None:
        panels.append((label if label is not None or not side_by_side else "tracks", tracks, vis))
    for name, value in (side_by_side or {}).items():
        panel_tracks, panel_vis = value if isinstance(value, tuple) else (value, None)
        panels.append((name, panel_tracks, panel_vis))
    if not panels:
        raise ValueError("nothing to draw: tracks is None and side_by_side is empty")
    for name, panel_tracks, panel_vis in panels:
        panel_tracks = np.asarray(panel_tracks)
        try:
            _check_tracks(panel_tracks, None if panel_vis is None else np.asarray(panel_vis), "t")
        except ValueError as err:
            raise ValueError(f"panel {name or 'tracks'}: {err}") from err
        if panel_tracks.shape[0] != images.shape[0]:
            raise ValueError(
                f"panel {name or 'tracks'}: tracks cover {panel_tracks.shape[0]} frames, images have {images.shape[0]}"
            )

    # 2. Draw every frame of every panel and place the panels side by side.
    gap = np.full((images.shape[1] * scale, 2 * scale, 3), GAP_RGB, dtype=np.uint8)
    frames = []
    for t, frame in enumerate(images):
        row = []
        for name, panel_tracks, panel_vis in panels:
            drawn = draw_tracks(
                frame,
                np.asarray(panel_tracks[t]),
                None if panel_vis is None else np.asarray(panel_vis[t]),
                image_size=image_size,
                hide_static=hide_static,
                static_threshold_px=static_threshold_px,
                scale=scale,
            )
            if name:
                _label(drawn, name, scale)
            row.extend([drawn, gap])
        frames.append(np.concatenate(row[:-1], axis=1))
    return np.stack(frames)


@contextlib.contextmanager
def _quiet_stderr():
    """Silence what C libraries print to file descriptor 2 meanwhile (OpenCV's FFmpeg notices)."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def write_video(frames: np.ndarray, path: str | os.PathLike, fps: float = 10.0) -> Path:
    """Write (t H W 3) uint8 RGB frames as GIF, MP4 (mp4v) or WebM (VP8, plays in browsers), chosen
    by the suffix of ``path``.

    The file is written under a temporary name in the same folder and moved into place when
    complete, so a crash never leaves a half-written video. A GIF merges identical consecutive
    frames into one longer frame (Pillow), which keeps the playback time.
    """
    _check_frames(frames, "frames", "t")
    if not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps}")
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise ValueError(f"unsupported video suffix {path.suffix!r} for {path}; use one of {VIDEO_SUFFIXES}")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=suffix)
    os.close(fd)
    try:
        if suffix == ".gif":
            from PIL import Image

            # Each frame's own 256-colour palette by fast octree quantisation: 4x faster than
            # Pillow's default median cut at the evaluation's 768 px grids, and as close to the
            # frame (PSNR 38.4 against 38.3 dB on a Meta-World frame with tracks drawn).
            images = [Image.fromarray(f).quantize(256, method=Image.Quantize.FASTOCTREE) for f in frames]
            images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], duration=1000.0 / fps, loop=0)
        else:
            height, width = frames.shape[1:3]
            with _quiet_stderr():  # FFmpeg's tag-fallback notice for VP8 in WebM (the file is fine)
                writer = cv2.VideoWriter(tmp, cv2.VideoWriter_fourcc(*FOURCC[suffix]), fps, (width, height))
            if not writer.isOpened():
                raise OSError(f"OpenCV cannot open a {FOURCC[suffix]} writer for {tmp}")
            try:
                for frame in frames:
                    writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
            finally:
                writer.release()
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    logger.info("wrote %d frames to %s", len(frames), path)
    return path


def render_track_video(
    images: np.ndarray,  # (t H W 3) uint8
    tracks: np.ndarray | None,  # (t h n 2) normalised (row, col)
    path: str | os.PathLike,
    *,
    vis: np.ndarray | None = None,  # (t h n) bool
    fps: float = 10.0,
    hide_static: bool = False,
    scale: int = 3,
    side_by_side: Mapping[str, np.ndarray | tuple[np.ndarray, np.ndarray | None]] | None = None,
    label: str | None = None,
    image_size: tuple[int, int] | None = None,
    static_threshold_px: float = 1.0,
) -> Path:
    """Draw tracks on every frame (``render_track_frames``) and write a GIF / MP4 atomically."""
    frames = render_track_frames(
        images,
        tracks,
        vis,
        hide_static=hide_static,
        scale=scale,
        side_by_side=side_by_side,
        label=label,
        image_size=image_size,
        static_threshold_px=static_threshold_px,
    )
    return write_video(frames, path, fps)


def episodes_per_task(windows: WindowDataset, max_tasks: int) -> list[int]:
    """The first episode of each of the first ``max_tasks`` tasks of the split (dataset episode indices)."""
    seen, out = set(), []
    for e, ref in enumerate(windows.refs):
        if ref.task not in seen and len(out) < max_tasks:
            seen.add(ref.task)
            out.append(e)
    return out


def tracks_gif(
    windows: WindowDataset, predict: Callable[[list[int]], dict[str, np.ndarray]], path: str | Path, max_tasks: int = 4
) -> Path:
    """True tracks next to each prediction, over every frame of one held-out episode per task.

    ``predict(sample_indices)`` returns ``{label: (t h n 2)}`` predicted tracks of the first view
    of those samples (one per frame); the episodes of up to ``max_tasks`` tasks play one after another.
    """
    frames, true, panels = [], [], {}
    for episode in episodes_per_task(windows, max_tasks):
        idx = windows.episode_windows(episode).tolist()
        view = windows.sample_views(idx[0])[0]
        frames.append(windows.frames(episode, view, np.arange(len(idx))))  # (t H W 3)
        true.append(np.stack([windows[i][keys.TRACKS][0].numpy() for i in idx]))  # (t h n 2)
        for label, tracks in predict(idx).items():
            panels.setdefault(label, []).append(tracks)
    return render_track_video(
        np.concatenate(frames),
        np.concatenate(true),
        path,
        label="true",
        side_by_side={k: np.concatenate(v) for k, v in panels.items()},
        image_size=tuple(windows.cfg.image_size),
    )
