"""Reader for LIBERO / robomimic HDF5 demo files (one file per task, many demos per file).

Shape legend: t - time (frames), H W - image size, d - proprio dim (7 joints + 2 gripper),
a - action dim (7).

Layout of a LIBERO demo file ``<suite>/<task>_demo.hdf5``::

    data/                           attrs: problem_info (JSON, key "language_instruction"), ...
      demo_<i>/
        obs/agentview_rgb           (t H W 3) uint8, stored upside down
        obs/eye_in_hand_rgb         (t H W 3) uint8, stored upside down
        obs/joint_states            (t 7)
        obs/gripper_states          (t 2)
        actions                     (t 7)

LIBERO renders with OpenGL's bottom-left origin, so its images are stored upside down. The
reader's ``orientation`` says how frames are turned upright:

- ``flip_vertical`` (the default): ``img[:, ::-1]``, the true view (a 512 px render of
  ``libero_object`` task 0: the milk carton's text reads correctly) and what the authors'
  preprocessing does before tracking;
- ``rotate180``: ``img[:, ::-1, ::-1]``, the mirror image of the true view left to right, our
  the convention of some LIBERO policy code; kept for data
  preprocessed that way;
- ``none``: as stored.

Track files record the orientation they were made on, and the datasets read the frames the same
way (``DataConfig.orientation = auto``), so the two are never mixed; our files from before the
orientation was recorded were made on ``rotate180`` frames and are read so.

Tracks are always in the frame of the images they were computed on; our track files record the
orientation they were made on.
"""

from __future__ import annotations

import functools
import json
import logging
import os
import re
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from amplify_wm.data import keys
from amplify_wm.data.hdf5 import attr_str, demo_keys, open_h5, read_array, read_sim_group, require
from amplify_wm.data.keys import SIM
from amplify_wm.data.reader import DataError, EpisodeReader, EpisodeRef

logger = logging.getLogger(__name__)

ORIENTATIONS = ("rotate180", "flip_vertical", "none")
# Which axes of the true view's pixel grid each orientation leaves reversed (rows, cols): the
# renderer's frames are the true view upside down, so a vertical flip restores it, and a 180°
# turn leaves it mirrored left to right.
TRUE_VIEW_FLIPS = {"flip_vertical": (False, False), "rotate180": (False, True), "none": (True, False)}


def upright(frames: np.ndarray, orientation: str) -> np.ndarray:
    """(... H W 3) frames as stored or rendered (upside down) -> turned by ``orientation``, contiguous.
    The one turn for the demos (``LiberoReader``) and the simulator's frames (``policy.libero_eval``)."""
    if orientation == "rotate180":
        frames = frames[..., ::-1, ::-1, :]
    elif orientation == "flip_vertical":
        frames = frames[..., ::-1, :, :]
    elif orientation != "none":
        raise ValueError(f"orientation must be one of {ORIENTATIONS}, got {orientation!r}")
    return np.ascontiguousarray(frames)


LIBERO_FPS = 20.0  # LIBERO records one frame per control step, robosuite control_freq=20
HDF5_SUFFIXES = (".hdf5", ".h5")
_DEMO_RE = re.compile(r"^demo_(\d+)$")


def task_from_filename(path: str | os.PathLike) -> str:
    """``open_the_drawer_demo.hdf5`` -> ``open_the_drawer``."""
    stem = Path(path).stem
    return stem[: -len("_demo")] if stem.endswith("_demo") else stem


class LiberoReader(EpisodeReader):
    """Episodes of LIBERO demo files: ``path`` is one ``.hdf5`` file or a folder of them.

    Args:
        path: a demo file or a folder holding ``*.hdf5`` demo files (not searched recursively).
        views: cameras to load; view ``v`` is read from ``obs/<v>_rgb``.
        suite: suite name of the refs; default the folder name (the file's folder for a file).
        orientation: how frames are turned upright (``ORIENTATIONS``, see the module docstring).
        image_size: (H, W) every image must have; a file with another size is a ``DataError``.
        tasks: task names to read (``<task>_demo.hdf5``; default all files); a missing one is a
            ``DataError`` naming the tasks there are.

    HDF5 files are opened lazily, kept open between loads, reopened in a forked child (a handle
    must not be shared across processes) and closed by ``close()``.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        views: tuple[str, ...] = ("agentview", "eye_in_hand"),
        suite: str | None = None,
        orientation: str = "flip_vertical",
        image_size: tuple[int, int] | None = None,
        tasks: list[str] | None = None,
    ) -> None:
        root = Path(path)
        if root.is_dir():
            files = sorted(p for p in root.iterdir() if p.is_file() and p.suffix in HDF5_SUFFIXES)
            if not files:
                raise DataError(f"no {'/'.join(HDF5_SUFFIXES)} demo files in folder {root}")
            default_suite = root.name
        elif root.is_file():
            files = [root]
            default_suite = root.resolve().parent.name
        else:
            raise DataError(f"LIBERO demo path does not exist: {root}")
        if tasks is not None:
            by_task = {task_from_filename(p): p for p in files}
            missing = [t for t in tasks if t not in by_task]
            if missing:
                raise DataError(f"no demo file for LIBERO task(s) {missing} in {root}; found {sorted(by_task)}")
            files = [by_task[t] for t in tasks]
        if isinstance(views, str) or not views or not all(isinstance(v, str) and v for v in views):
            raise ValueError(f"views must be a non-empty tuple of view names, got {views!r}")
        if image_size is not None and (len(image_size) != 2 or min(image_size) <= 0):
            raise ValueError(f"image_size must be (H, W) with positive sizes, got {image_size}")

        self.files: list[Path] = files
        self.views = tuple(views)
        self.suite = suite if suite is not None else default_suite
        if orientation not in ORIENTATIONS:
            raise ValueError(f"orientation must be one of {ORIENTATIONS}, got {orientation!r}")
        self.orientation = orientation
        self.image_size = tuple(image_size) if image_size is not None else None
        self._handles: dict[Path, h5py.File] = {}
        self._pid = os.getpid()
        self._refs: list[EpisodeRef] | None = None
        self._ref_paths: dict[EpisodeRef, Path] = {}

    # ------------------------------------------------------------------ files

    def _file(self, path: Path) -> h5py.File:
        """The open handle of ``path``; a forked child drops its parent's handles and reopens."""
        if os.getpid() != self._pid:
            # Do not close the inherited handles: they belong to the parent process.
            self._handles = {}
            self._pid = os.getpid()
        handle = self._handles.get(path)
        if handle is None or not handle.id.valid:
            handle = open_h5(path)
            self._handles[path] = handle
        return handle

    def close(self) -> None:
        if os.getpid() == self._pid:
            for handle in self._handles.values():
                if handle.id.valid:
                    handle.close()
        self._handles = {}

    def __enter__(self) -> LiberoReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __getstate__(self) -> dict[str, Any]:
        # h5py handles cannot be pickled (spawned DataLoader workers): the copy reopens lazily.
        state = self.__dict__.copy()
        state["_handles"] = {}
        return state

    # ------------------------------------------------------------------ episodes

    def refs(self) -> list[EpisodeRef]:
        if self._refs is None:
            refs, ref_paths = [], {}
            for path in self.files:
                data = require(self._file(path), "data", "the LIBERO demo group")
                task = task_from_filename(path)
                names = demo_keys(data)
                ignored = sorted(set(data.keys()) - set(names))
                if ignored:
                    logger.warning("%s: ignoring non-demo entries of 'data': %s", path, ignored)
                if not names:
                    raise DataError(f"{path}: no demo_<i> groups in 'data'")
                for name in names:
                    index = int(_DEMO_RE.match(name).group(1))
                    ref = EpisodeRef(self.suite, task, index, str(path))
                    if ref in ref_paths:
                        raise DataError(f"episode {ref.name} is in both {ref_paths[ref]} and {path}")
                    refs.append(ref)
                    ref_paths[ref] = path
            self._refs, self._ref_paths = refs, ref_paths
        return list(self._refs)

    def _demo(self, ref: EpisodeRef) -> tuple[Path, h5py.Group, h5py.Group]:
        """(file, its 'data' group, the demo group) of ``ref``."""
        if self._refs is None:
            self.refs()
        path = self._ref_paths.get(ref)
        if path is None:
            raise DataError(f"episode {ref.name} is not in this reader (files: {self.files})")
        data = require(self._file(path), "data", "the LIBERO demo group")
        return path, data, require(data, f"demo_{ref.index}")

    def frames(self, ref: EpisodeRef, view: str, index) -> np.ndarray:
        """Only frames ``index`` of one view, checked and turned upright like ``load``'s."""
        path, _, demo = self._demo(ref)
        return self._read_view(path, require(demo, "obs"), view, index)

    def instruction(self, ref: EpisodeRef) -> str:
        path, data, _ = self._demo(ref)
        return self._instruction(path, data)

    def load(self, ref: EpisodeRef, with_sim: bool = False) -> dict[str, Any]:
        # 1. Locate the demo group.
        path, data, demo = self._demo(ref)
        obs = require(demo, "obs")

        # 2. Images of every view, checked and flipped upright.
        images = {view: self._read_view(path, obs, view) for view in self.views}

        # 3. Proprio = joint states ++ gripper states; actions.
        joints = self._read_2d(path, obs, "joint_states")
        gripper = self._read_2d(path, obs, "gripper_states")
        actions = self._read_2d(path, demo, "actions")
        proprio = np.concatenate([joints, gripper], axis=-1)

        # 4. Every stream must have the same number of frames.
        lengths = {f"obs/{v}_rgb": img.shape[0] for v, img in images.items()}
        lengths |= {"obs/joint_states": len(joints), "obs/gripper_states": len(gripper)}
        lengths["actions"] = len(actions)
        if len(set(lengths.values())) != 1:
            raise DataError(f"{path}: demo_{ref.index} streams differ in length: {lengths}")

        ep = {
            keys.IMAGES: images,
            keys.PROPRIO: proprio,
            keys.ACTIONS: actions,
            keys.INSTRUCTION: self._instruction(path, data),
            keys.EPISODE_ID: ref,
            keys.FPS: LIBERO_FPS,
        }
        if with_sim:
            ep[SIM] = self.load_sim(ref)
        return ep

    def load_sim(self, ref: EpisodeRef) -> dict[str, Any]:
        """The simulator state ``amplify-wm data libero`` records (``write_sim_group``'s layout,
        depth and body ids stored upside down like the frames), turned like the frames; per camera
        ``flip_rows`` / ``flip_cols`` map the true view's pixels to the frames as read. LIBERO's own
        downloads have no such group (a clear error: track them with opencv or cotracker)."""
        _, _, demo = self._demo(ref)
        sim = read_sim_group(demo, self.views, "amplify-wm data libero")
        flip_rows, flip_cols = TRUE_VIEW_FLIPS[self.orientation]
        for cam in sim["cameras"].values():
            for name in ("depth", "body_id"):
                cam[name] = upright(cam[name][..., None], self.orientation)[..., 0]
            cam["flip_rows"], cam["flip_cols"] = flip_rows, flip_cols
        return sim

    def low_dim(self, ref: EpisodeRef) -> dict[str, Any]:
        """Proprio (joint ++ gripper states) and actions only, as ``load`` builds them, without frames."""
        path, _, demo = self._demo(ref)
        obs = require(demo, "obs")
        out = {}
        if "joint_states" in obs and "gripper_states" in obs:
            out[keys.PROPRIO] = np.concatenate(
                [self._read_2d(path, obs, "joint_states"), self._read_2d(path, obs, "gripper_states")], axis=-1
            )
        if "actions" in demo:
            out[keys.ACTIONS] = self._read_2d(path, demo, "actions")
        return out

    # ------------------------------------------------------------------ helpers

    def _read_view(self, path: Path, obs: h5py.Group, view: str, index=None) -> np.ndarray:
        """(t H W 3) frames of ``view`` (all, or ``index``: an int -> (H W 3)), turned upright."""
        key = f"{view}_rgb"
        if key not in obs:
            available = sorted(k[: -len("_rgb")] for k in obs.keys() if k.endswith("_rgb"))
            raise DataError(f"{path}: unknown view '{view}' in '{obs.name}' (no '{key}'); available views: {available}")
        dset = require(obs, key)
        if dset.dtype != np.uint8 or dset.ndim != 4 or dset.shape[-1] != 3:
            raise DataError(
                f"{path}: '{obs.name}/{key}' must be (t H W 3) uint8, got shape {dset.shape} dtype {dset.dtype}"
            )
        if self.image_size is not None and dset.shape[1:3] != self.image_size:
            raise DataError(f"{path}: '{obs.name}/{key}' has image size {dset.shape[1:3]}, expected {self.image_size}")
        if index is None:
            img = read_array(obs, key)
        else:
            try:
                img = dset[index]
            except (OSError, RuntimeError) as err:
                raise DataError(f"{path}: cannot read '{dset.name}' frames {index} (truncated file?): {err}") from err
        return upright(img, self.orientation)

    @staticmethod
    def _read_2d(path: Path, group: h5py.Group, key: str) -> np.ndarray:
        arr = read_array(group, key)  # (t d)
        if arr.ndim != 2 or not np.issubdtype(arr.dtype, np.number):
            raise DataError(
                f"{path}: '{group.name}/{key}' must be a (t d) numeric array, got shape {arr.shape} dtype {arr.dtype}"
            )
        arr = arr.astype(np.float32)
        if not np.isfinite(arr).all():
            raise DataError(f"{path}: '{group.name}/{key}' holds NaN or inf values")
        return arr

    @staticmethod
    def _instruction(path: Path, data: h5py.Group) -> str:
        """The task's instruction: ``problem_info``'s ``language_instruction`` (else the file name),
        mapped from the BDDL file's wording to ``task.language`` (``benchmark_instruction``)."""
        if "problem_info" not in data.attrs:
            return task_from_filename(path).replace("_", " ")
        raw = attr_str(data.attrs["problem_info"])
        try:
            info = json.loads(raw)
            instruction = info["language_instruction"]
        except (json.JSONDecodeError, KeyError, TypeError) as err:
            raise DataError(
                f"{path}: 'data' attribute problem_info must be JSON with a "
                f"'language_instruction' key, got {raw[:200]!r}"
            ) from err
        if not isinstance(instruction, str) or not instruction.strip():
            raise DataError(f"{path}: problem_info language_instruction is empty or not a string")
        problem = info.get("problem_name")
        legacy = problem == "Libero" and int(data.attrs.get("format_version", 0)) == 1  # ours, before LIBERO's names
        if problem is not None and not legacy and problem not in libero_tasks()["problems"]:
            raise DataError(
                f"{path}: problem_info names the unknown LIBERO problem {problem!r}; "
                f"LIBERO's are {sorted(libero_tasks()['problems'])}"
            )
        return benchmark_instruction(task_from_filename(path), instruction.strip(), path)


@functools.lru_cache(maxsize=1)
def libero_tasks() -> dict[str, Any]:
    """LIBERO's 130 tasks (five suites): per task name its suite, BDDL problem, the instruction its BDDL
    file states and ``task.language``; and the BDDL problem classes. Written from the installed LIBERO
    by ``scripts/libero_instructions.py`` (a test checks it against the package)."""
    return json.loads((Path(__file__).with_name("libero_tasks.json")).read_text())


def benchmark_instruction(task: str, instruction: str, path: str | os.PathLike = "") -> str:
    """The instruction LIBERO's benchmark prompts task ``task`` with (``task.language``), for the one a
    demo file states. LIBERO's downloads carry the BDDL file's wording, which differs for 29 of the 130
    tasks ("pick the akita black bowl ..." for "pick up the black bowl ..."); a policy trained on it would
    be prompted with another sentence at evaluation. A task LIBERO does not have keeps its own; a LIBERO
    task whose file states neither of its two sentences is a ``DataError``."""
    entry = libero_tasks()["tasks"].get(task)
    if entry is None:
        return instruction
    if instruction not in (entry["bddl_language"], entry["language"]):
        raise DataError(
            f"{path}: states the instruction {instruction!r} for LIBERO task {task}, whose BDDL file says "
            f"{entry['bddl_language']!r} and benchmark {entry['language']!r}"
        )
    return entry["language"]
