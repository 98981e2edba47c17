"""Reader for a folder of action-free videos (human or robot videos without actions).

Shape legend: t - time (frames), H W - image size.

Layout: ``<root>/<task folders…>/<name>.{mp4,webm,gif,avi}``, searched recursively, with an
optional sidecar ``<name>.txt`` holding the language instruction. One video is one episode; its
task is the folder path relative to the root (the root's name for videos directly in it), and
its instruction is the sidecar's text, else the folder name with ``_`` / ``-`` read as spaces.
Episodes carry no ``PROPRIO`` / ``ACTIONS`` keys.
"""

from __future__ import annotations

import logging
import math
import os
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from amplify_wm.data import keys
from amplify_wm.data.reader import DataError, EpisodeReader, EpisodeRef

logger = logging.getLogger(__name__)

VIDEO_SUFFIXES = (".mp4", ".webm", ".gif", ".avi")
DEFAULT_FPS = 30.0


def find_videos(root: Path) -> list[Path]:
    """Every video under ``root`` (recursive), sorted by relative path for a stable order."""
    found = [p for p in root.rglob("*") if p.is_file() and p.suffix.lower() in VIDEO_SUFFIXES]
    return sorted(found, key=lambda p: p.relative_to(root).as_posix())


def instruction_from_name(name: str) -> str:
    """``pick_up-the_cup`` -> ``pick up the cup``."""
    return " ".join(name.replace("_", " ").replace("-", " ").split())


def read_video(
    path: str | os.PathLike,
    image_size: tuple[int, int] | None = None,
    max_frames: int | None = None,
    default_fps: float = DEFAULT_FPS,
) -> tuple[np.ndarray, float]:
    """Decode a video to ``((t H W 3) uint8 RGB, fps)``; frames resized with INTER_AREA to
    ``image_size=(H, W)`` when given. A video that cannot be decoded or has no frame is a
    ``DataError`` naming the file."""
    path = Path(path)
    frames, fps = _read_cv2(path, max_frames)
    if not frames and path.suffix.lower() == ".gif":
        logger.debug("cv2 could not decode %s, falling back to imageio", path)
        frames, fps = _read_imageio_gif(path, max_frames)
    if not frames:
        raise DataError(f"cannot decode video {path}: no frame could be read (corrupt or empty?)")
    if fps is None or not math.isfinite(fps) or fps <= 0:
        logger.debug("%s: no frame rate in the container, using %s", path, default_fps)
        fps = default_fps

    shapes = {f.shape for f in frames}
    if len(shapes) != 1:
        raise DataError(f"video {path}: frames change size mid-video: {sorted(shapes)}")
    if image_size is not None and frames[0].shape[:2] != tuple(image_size):
        dsize = (image_size[1], image_size[0])  # cv2 takes (W, H)
        frames = [cv2.resize(f, dsize, interpolation=cv2.INTER_AREA) for f in frames]
    return np.stack(frames), float(fps)


def _read_cv2(path: Path, max_frames: int | None) -> tuple[list[np.ndarray], float | None]:
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            return [], None
        fps = cap.get(cv2.CAP_PROP_FPS)
        frames = []
        while max_frames is None or len(frames) < max_frames:
            ok, bgr = cap.read()
            if not ok:
                break
            if bgr.ndim == 2:  # some codecs decode grayscale
                bgr = cv2.cvtColor(bgr, cv2.COLOR_GRAY2BGR)
            frames.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
        return frames, fps
    finally:
        cap.release()


def _read_imageio_gif(path: Path, max_frames: int | None) -> tuple[list[np.ndarray], float | None]:
    import imageio.v3 as iio  # only needed for GIFs OpenCV cannot read

    try:
        stack = iio.imread(path, index=None, plugin="pillow")  # (t H W c) or (t H W)
        meta = iio.immeta(path, plugin="pillow")
    except Exception as err:  # imageio raises many types for corrupt files
        raise DataError(f"cannot decode GIF {path}: {err}") from err
    if stack.ndim == 3:
        stack = stack[..., None]
    if stack.ndim != 4:
        raise DataError(f"GIF {path} decoded to shape {stack.shape}, expected (t H W c)")
    if stack.shape[-1] == 1:
        stack = np.repeat(stack, 3, axis=-1)
    frames = [np.ascontiguousarray(f[..., :3], dtype=np.uint8) for f in stack[:max_frames]]
    duration_ms = meta.get("duration")
    return frames, (1000.0 / duration_ms if duration_ms else None)


class VideoFolderReader(EpisodeReader):
    """Episodes of a folder of action-free videos.

    Args:
        root: folder searched recursively for ``*.mp4, *.webm, *.gif, *.avi``.
        suite: suite name of the refs; default the root folder's name.
        image_size: (H, W) to resize frames to (cv2.INTER_AREA); default the stored size.
        max_frames: keep at most this many frames from the start of each video.
        view: the single view name under ``keys.IMAGES``.
        default_fps: frame rate for containers that store none.
    """

    def __init__(
        self,
        root: str | os.PathLike,
        suite: str | None = None,
        image_size: tuple[int, int] | None = None,
        max_frames: int | None = None,
        view: str = "video",
        default_fps: float = DEFAULT_FPS,
    ) -> None:
        root = Path(root)
        if not root.is_dir():
            raise DataError(f"video root is not a folder: {root}")
        if image_size is not None and (len(image_size) != 2 or min(image_size) <= 0):
            raise ValueError(f"image_size must be (H, W) with positive sizes, got {image_size}")
        if max_frames is not None and max_frames < 1:
            raise ValueError(f"max_frames must be >= 1 or None, got {max_frames}")
        if not view:
            raise ValueError("view must be a non-empty name")
        if not default_fps > 0:
            raise ValueError(f"default_fps must be > 0, got {default_fps}")

        self.root = root
        self.suite = suite if suite is not None else root.resolve().name
        self.image_size = tuple(image_size) if image_size is not None else None
        self.max_frames = max_frames
        self.views = (view,)
        self.default_fps = float(default_fps)
        self._refs: list[EpisodeRef] | None = None
        self._ref_paths: dict[EpisodeRef, Path] = {}

    def _task(self, video: Path) -> str:
        rel = video.parent.relative_to(self.root).as_posix()
        return self.root.resolve().name if rel == "." else rel

    def refs(self) -> list[EpisodeRef]:
        if self._refs is None:
            videos = find_videos(self.root)
            if not videos:
                raise DataError(f"no {'/'.join(VIDEO_SUFFIXES)} videos under {self.root}")
            refs, ref_paths, per_task = [], {}, {}
            for video in videos:
                task = self._task(video)
                index = per_task.get(task, 0)
                per_task[task] = index + 1
                ref = EpisodeRef(self.suite, task, index, str(video))
                refs.append(ref)
                ref_paths[ref] = video
            self._refs, self._ref_paths = refs, ref_paths
        return list(self._refs)

    def load(self, ref: EpisodeRef) -> dict[str, Any]:
        if self._refs is None:
            self.refs()
        video = self._ref_paths.get(ref)
        if video is None:
            raise DataError(f"episode {ref.name} is not under {self.root}")
        frames, fps = read_video(video, self.image_size, self.max_frames, self.default_fps)
        return {
            keys.IMAGES: {self.views[0]: frames},
            keys.INSTRUCTION: self._instruction(video),
            keys.EPISODE_ID: ref,
            keys.FPS: fps,
        }

    def _instruction(self, video: Path) -> str:
        sidecar = video.with_suffix(".txt")
        if sidecar.is_file():
            text = " ".join(sidecar.read_text(encoding="utf-8").split())
            if not text:
                raise DataError(f"instruction file {sidecar} is empty")
            return text
        folder = video.parent.name if video.parent != self.root else self.root.resolve().name
        return instruction_from_name(folder)
