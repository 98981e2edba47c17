"""LeRobot datasets, read from a local folder and written from our demos (the ``lerobot`` extra:
pyarrow, pandas and PyAV).

Shape legend: t - frames, H W - image size, d - state dim, a - action dim.

Two layouts are in use, both read here (``meta/info.json``'s ``codebase_version``):

- **v2.0 / v2.1**: one parquet file and one mp4 per camera for each episode,
  ``data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet`` and
  ``videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4``, with
  ``meta/episodes.jsonl`` (index, tasks, length) and ``meta/tasks.jsonl`` (task_index, task).
  LIBERO, DROID and Bridge are shared this way.
- **v3.0**: episodes concatenated in chunked files, ``data/chunk-{c:03d}/file-{f:03d}.parquet``
  and ``videos/{video_key}/chunk-{c:03d}/file-{f:03d}.mp4``; ``meta/episodes/…parquet`` says where
  each episode lies (``dataset_from_index`` / ``dataset_to_index`` rows, ``videos/<key>/from_timestamp``
  into its video file) and ``meta/tasks.parquet`` holds the task strings.

An episode's frames come from its camera features: ``observation.images.<view>`` (or a feature
named ``view`` exactly), stored as ``video`` (mp4, decoded with PyAV) or ``image`` (PNG bytes in the
parquet rows). Its proprio is ``state_key`` (default ``observation.state``) and its actions
``action_key`` (default ``action``), each left out where the dataset has none (action-free video);
its instruction is its first task string. ``EpisodeRef.task`` is that string as a name
(``put the bowl`` -> ``put_the_bowl``), so tracks, splits and ``tasks`` lists name it so.

``write_lerobot`` writes v3.0, the layout ``lerobot`` >= 0.4 writes and loads, one data, video and
episodes file per task, so a killed export resumes at the first unfinished task.
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from amplify_wm.config import atomic_path, atomic_write_text
from amplify_wm.data import keys
from amplify_wm.data.reader import DataError, EpisodeReader, EpisodeRef

VERSIONS = ("v2.0", "v2.1", "v3.0")
WRITTEN_VERSION = "v3.0"
CHUNK_SIZE = 1000  # files per chunk folder, lerobot's DEFAULT_CHUNK_SIZE
IMAGE_PREFIX = "observation.images."


def _require_extra():
    try:
        import av  # noqa: F401
        import pandas  # noqa: F401
        import pyarrow  # noqa: F401
    except ImportError as err:
        raise DataError(f"LeRobot datasets need the lerobot extra (pip install -e '.[lerobot]'): {err}") from err


def task_name(task: str) -> str:
    """A task string as a name: lowercase words joined by ``_`` (``Put the bowl.`` -> ``put_the_bowl``)."""
    name = "_".join(re.findall(r"[a-z0-9]+", task.lower()))
    return name or "task"


def decode_video(path: Path, start_s: float, count: int, fps: float) -> np.ndarray:
    """``count`` (t H W 3) uint8 RGB frames of an mp4 from time ``start_s`` on (PyAV); fewer frames
    than asked for is a ``DataError`` naming the file."""
    import av

    frames = []
    try:
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            if start_s > 0:
                container.seek(int(start_s / stream.time_base), stream=stream, backward=True)
            for frame in container.decode(stream):
                if frame.time is not None and frame.time < start_s - 0.5 / fps:
                    continue
                frames.append(frame.to_ndarray(format="rgb24"))
                if len(frames) == count:
                    break
    except (av.error.FFmpegError, OSError) as err:
        raise DataError(f"cannot decode LeRobot video {path}: {err}") from err
    if len(frames) != count:
        raise DataError(
            f"{path}: {len(frames)} frames from {start_s:.3f} s, but the episode has {count} "
            "(mismatched frame counts: a truncated video, or metadata from another dataset)"
        )
    return np.stack(frames)


class LeRobotReader(EpisodeReader):
    """Episodes of a LeRobot dataset folder (``meta/info.json``, ``data/``, ``videos/``).

    Args:
        path: the dataset's root folder.
        views: cameras to load: ``agentview`` reads the feature ``observation.images.agentview``;
            a full feature name is taken as it is. Default every camera feature.
        suite: suite name of the refs; default the folder's name.
        image_size: (H, W) to resize frames to (cv2.INTER_AREA); default the stored size.
        tasks: task names (``task_name`` of the task strings) to read; default all.
        state_key / action_key: the features read as proprio and actions.
        orientation: ``none`` (default), ``flip_vertical`` or ``rotate180``, how stored frames are
            turned upright (``amplify_wm.data.libero.upright``; some LIBERO conversions store them
            turned by 180 degrees).
    """

    def __init__(
        self,
        path: str | os.PathLike,
        views: tuple[str, ...] | list[str] | None = None,
        suite: str | None = None,
        image_size: tuple[int, int] | None = None,
        tasks: list[str] | None = None,
        state_key: str = "observation.state",
        action_key: str = "action",
        orientation: str = "none",
    ) -> None:
        _require_extra()
        from amplify_wm.data.libero import ORIENTATIONS

        self.root = Path(path)
        info_path = self.root / "meta" / "info.json"
        if not info_path.is_file():
            raise DataError(f"{self.root} is not a LeRobot dataset: no meta/info.json")
        try:
            self.info = json.loads(info_path.read_text())
            self.version = str(self.info["codebase_version"])
            self.fps = float(self.info["fps"])
            self.features = dict(self.info["features"])
        except (json.JSONDecodeError, KeyError, TypeError, ValueError) as err:
            raise DataError(f"{info_path}: not a LeRobot info.json (codebase_version, fps, features): {err}") from err
        if self.version not in VERSIONS:
            raise DataError(
                f"{info_path}: LeRobot dataset version {self.version!r} is not read here; "
                f"it reads {', '.join(VERSIONS)}"
            )
        self._keys = self._camera_keys(views)
        self.views = tuple(self._keys)
        if orientation not in ORIENTATIONS:
            raise ValueError(f"orientation must be one of {ORIENTATIONS}, got {orientation!r}")
        if image_size is not None and (len(image_size) != 2 or min(image_size) <= 0):
            raise ValueError(f"image_size must be (H, W) with positive sizes, got {image_size}")
        self.orientation = orientation
        self.image_size = tuple(image_size) if image_size is not None else None
        self.state_key = state_key if state_key in self.features else None
        self.action_key = action_key if action_key in self.features else None
        self.suite = suite if suite is not None else self.root.resolve().name
        self._episodes = self._read_episodes()
        by_task: dict[str, list[int]] = {}
        for i, ep in self._episodes.items():
            by_task.setdefault(task_name(ep["task"]), []).append(i)
        if tasks is not None:
            missing = [t for t in tasks if t not in by_task]
            if missing:
                raise DataError(f"{self.root}: no episodes of task(s) {missing}; its tasks: {sorted(by_task)}")
            keep = set(tasks)
            self._episodes = {i: ep for i, ep in self._episodes.items() if task_name(ep["task"]) in keep}
        self._task_of = {i: task_name(ep["task"]) for i, ep in self._episodes.items()}

    # ------------------------------------------------------------------ metadata

    def _camera_keys(self, views) -> dict[str, str]:
        """view name -> its camera feature (``observation.images.<view>``, or the feature ``view``)."""
        cameras = [k for k, f in self.features.items() if f.get("dtype") in ("video", "image")]
        if views is None:
            views = [k[len(IMAGE_PREFIX) :] if k.startswith(IMAGE_PREFIX) else k for k in cameras]
        if isinstance(views, str) or not views:
            raise ValueError(f"views must be a non-empty list of camera names, got {views!r}")
        out = {}
        for v in views:
            key = v if v in self.features else IMAGE_PREFIX + v
            if key not in cameras:
                raise DataError(f"{self.root}: no camera {v!r} (feature {key!r}); its cameras: {cameras}")
            out[v] = key
        return out

    def _read_episodes(self) -> dict[int, dict[str, Any]]:
        """episode index -> its task, length and where its rows and frames lie."""
        return self._v3_episodes() if self.version == "v3.0" else self._v2_episodes()

    def _v3_episodes(self) -> dict[int, dict[str, Any]]:
        import pandas as pd

        meta = self.root / "meta"
        out: dict[int, dict[str, Any]] = {}
        files = sorted((meta / "episodes").rglob("*.parquet"))
        if not files:
            raise DataError(f"{meta}: no episodes/*.parquet (a v3.0 dataset lists its episodes there)")
        for f in files:
            for row in pd.read_parquet(f).to_dict("records"):
                i = int(row["episode_index"])
                names = list(row.get("tasks") if row.get("tasks") is not None else [])
                ep = {
                    "task": str(names[0]) if names else "",
                    "length": int(row["length"]),
                    "data": self.root
                    / self.info["data_path"].format(
                        chunk_index=int(row["data/chunk_index"]), file_index=int(row["data/file_index"])
                    ),
                    "videos": {},
                }
                for key in self._keys.values():
                    if self.features[key]["dtype"] != "video":
                        continue
                    prefix = f"videos/{key}/"
                    if prefix + "chunk_index" not in row:
                        raise DataError(f"{f}: episode {i} has no video of camera {key!r}")
                    path = self.root / self.info["video_path"].format(
                        video_key=key,
                        chunk_index=int(row[prefix + "chunk_index"]),
                        file_index=int(row[prefix + "file_index"]),
                    )
                    ep["videos"][key] = (path, float(row[prefix + "from_timestamp"]))
                out[i] = ep
        return dict(sorted(out.items()))

    def _v2_episodes(self) -> dict[int, dict[str, Any]]:
        meta = self.root / "meta"
        out: dict[int, dict[str, Any]] = {}
        episodes_file = meta / "episodes.jsonl"
        if not episodes_file.is_file():
            raise DataError(f"{meta}: no episodes.jsonl (a {self.version} dataset lists its episodes there)")
        chunk_size = int(self.info.get("chunks_size", CHUNK_SIZE))
        for n, line in enumerate(episodes_file.read_text().splitlines()):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
                i, length = int(row["episode_index"]), int(row["length"])
            except (json.JSONDecodeError, KeyError, TypeError, ValueError) as err:
                raise DataError(f"{episodes_file}: line {n + 1} is not an episode record: {err}") from err
            chunk = i // chunk_size
            ep = {
                "task": str((row.get("tasks") or [""])[0]),
                "length": length,
                "data": self.root / self.info["data_path"].format(episode_chunk=chunk, episode_index=i),
                "videos": {
                    key: (
                        self.root / self.info["video_path"].format(episode_chunk=chunk, video_key=key, episode_index=i),
                        0.0,
                    )
                    for key in self._keys.values()
                    if self.features[key]["dtype"] == "video"
                },
            }
            out[i] = ep
        if not out:
            raise DataError(f"{episodes_file}: no episodes")
        return dict(sorted(out.items()))

    # ------------------------------------------------------------------ episodes

    def refs(self) -> list[EpisodeRef]:
        return [EpisodeRef(self.suite, self._task_of[i], i, str(self.root)) for i in self._episodes]

    def _episode(self, ref: EpisodeRef) -> dict[str, Any]:
        ep = self._episodes.get(ref.index)
        if ep is None or self._task_of[ref.index] != ref.task:
            raise DataError(f"episode {ref.name} is not in the LeRobot dataset {self.root}")
        return ep

    def _rows(self, ep: dict[str, Any], index: int, columns: list[str]) -> dict[str, Any]:
        """The episode's parquet rows, in frame order: {column: list of values}."""
        import pyarrow.parquet as pq

        path = ep["data"]
        if not path.is_file():
            raise DataError(f"{self.root}: episode {index}'s data file {path} is missing")
        cols = ["episode_index", "frame_index"] + [c for c in columns if c not in ("episode_index", "frame_index")]
        try:
            table = pq.read_table(path, columns=cols, filters=[("episode_index", "==", index)])
        except (OSError, ValueError) as err:  # pyarrow's ArrowInvalid is a ValueError
            raise DataError(f"{path}: cannot read columns {cols} of episode {index}: {err}") from err
        table = table.sort_by("frame_index")
        if table.num_rows != ep["length"]:
            raise DataError(
                f"{path}: episode {index} has {table.num_rows} rows, its metadata says {ep['length']} frames "
                "(mismatched frame counts)"
            )
        return {c: table.column(c).to_pylist() for c in columns}

    def _array(self, values: list, path: Path, key: str) -> np.ndarray:
        arr = np.asarray(values, dtype=np.float32)
        if arr.ndim == 1:
            arr = arr[:, None]
        if arr.ndim != 2 or not np.isfinite(arr).all():
            raise DataError(f"{path}: feature {key!r} must be finite (t d) numbers, got shape {arr.shape}")
        return arr

    def _frames(self, ref: EpisodeRef, ep: dict[str, Any], view: str, rows: dict | None) -> np.ndarray:
        from amplify_wm.data.libero import upright

        key = self._keys[view]
        if self.features[key]["dtype"] == "video":
            path, start = ep["videos"][key]
            if not path.is_file():
                raise DataError(f"{self.root}: episode {ref.index}'s video {path} is missing")
            frames = decode_video(path, start, ep["length"], self.fps)
        else:
            rows = rows if rows is not None else self._rows(ep, ref.index, [key])
            frames = np.stack([_decode_image(v, ep["data"], key) for v in rows[key]])
        frames = upright(frames, self.orientation)
        if self.image_size is not None and frames.shape[1:3] != self.image_size:
            dsize = (self.image_size[1], self.image_size[0])
            frames = np.stack([cv2.resize(f, dsize, interpolation=cv2.INTER_AREA) for f in frames])
        return frames

    def _low_keys(self) -> list[str]:
        return [k for k in (self.state_key, self.action_key) if k]

    def _low_dim(self, rows: dict, path: Path) -> dict[str, np.ndarray]:
        """``PROPRIO`` / ``ACTIONS`` of an episode's rows, whichever the dataset has."""
        out = {}
        for name, key in ((keys.PROPRIO, self.state_key), (keys.ACTIONS, self.action_key)):
            if key:
                out[name] = self._array(rows[key], path, key)
        return out

    def load(self, ref: EpisodeRef) -> dict[str, Any]:
        ep = self._episode(ref)
        image_cols = [k for k in self._keys.values() if self.features[k]["dtype"] == "image"]
        rows = self._rows(ep, ref.index, self._low_keys() + image_cols)
        return {
            keys.IMAGES: {v: self._frames(ref, ep, v, rows) for v in self.views},
            keys.INSTRUCTION: self.instruction(ref),
            keys.EPISODE_ID: ref,
            keys.FPS: self.fps,
            **self._low_dim(rows, ep["data"]),
        }

    def frames(self, ref: EpisodeRef, view: str, index) -> np.ndarray:
        return self._frames(ref, self._episode(ref), view, None)[index]

    def instruction(self, ref: EpisodeRef) -> str:
        return self._episode(ref)["task"] or ref.task.replace("_", " ")

    def low_dim(self, ref: EpisodeRef) -> dict[str, Any]:
        ep = self._episode(ref)
        return self._low_dim(self._rows(ep, ref.index, self._low_keys()), ep["data"])


def _decode_image(value: Any, path: Path, key: str) -> np.ndarray:
    """An ``image`` feature's value (``{"bytes": PNG/JPEG, "path": ...}``) -> (H W 3) uint8 RGB."""
    raw = value.get("bytes") if isinstance(value, dict) else value
    img = None if raw is None else cv2.imdecode(np.frombuffer(raw, np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise DataError(f"{path}: a frame of image feature {key!r} cannot be decoded")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


# ---------------------------------------------------------------------- writing (v3.0)


class _VideoWriter:
    """One mp4 written with PyAV frame by frame, under a temporary name until ``close``."""

    def __init__(self, path: Path, fps: float, size: tuple[int, int], codec: str, crf: int):
        import av

        os.environ.setdefault("SVT_LOG", "1")  # SVT-AV1's banner and settings to stderr: errors only
        self._atomic = atomic_path(path)
        tmp = self._atomic.__enter__()
        self.container = av.open(str(tmp), "w", format="mp4")
        self.stream = self.container.add_stream(codec, rate=int(round(fps)))
        self.stream.height, self.stream.width = size
        self.stream.pix_fmt = "yuv420p"
        self.stream.options = {"g": "2", "crf": str(crf)}  # lerobot's encoding: a key frame every 2
        self.count = 0

    def write(self, frames: np.ndarray) -> None:
        import av

        for f in frames:
            frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(f), format="rgb24")
            frame.pts = self.count
            self.count += 1
            for packet in self.stream.encode(frame):
                self.container.mux(packet)

    def close(self, ok: bool = True) -> None:
        if ok:
            for packet in self.stream.encode():
                self.container.mux(packet)
        self.container.close()
        self._atomic.__exit__(*((None, None, None) if ok else (RuntimeError, RuntimeError("aborted"), None)))


def _stats(values: np.ndarray) -> dict[str, list]:
    """lerobot's per-feature stats of (t ...) values over axis 0 (images: per channel, in [0, 1])."""
    v = values.astype(np.float64)
    if v.ndim == 4:  # (t H W 3) frames -> per channel (3 1 1), as lerobot keeps them
        v = v.reshape(-1, 3) / 255.0
        shape = (3, 1, 1)
    else:
        shape = v.shape[1:]
    return {
        "min": v.min(0).reshape(shape).tolist(),
        "max": v.max(0).reshape(shape).tolist(),
        "mean": v.mean(0).reshape(shape).tolist(),
        "std": v.std(0).reshape(shape).tolist(),
        "count": [int(len(values))],
    }


def _merge_stats(parts: list[dict[str, list]]) -> dict[str, list]:
    """Stats of the union of several parts (weighted means and pooled variances)."""
    counts = np.array([p["count"][0] for p in parts], np.float64)
    mean = [np.array(p["mean"]) for p in parts]
    var = [np.array(p["std"]) ** 2 for p in parts]
    total = counts.sum()
    m = sum(c * x for c, x in zip(counts, mean)) / total
    v = sum(c * (s + (x - m) ** 2) for c, s, x in zip(counts, var, mean)) / total
    return {
        "min": np.minimum.reduce([np.array(p["min"]) for p in parts]).tolist(),
        "max": np.maximum.reduce([np.array(p["max"]) for p in parts]).tolist(),
        "mean": m.tolist(),
        "std": np.sqrt(v).tolist(),
        "count": [int(total)],
    }


def _chunk_file(k: int) -> dict[str, int]:
    return {"chunk_index": k // CHUNK_SIZE, "file_index": k % CHUNK_SIZE}


DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"


class _Export:
    """The running totals of one export: indices, tasks, features and stats so far."""

    def __init__(self, out: Path, codec: str, crf: int):
        self.out, self.codec, self.crf = out, codec, crf
        self.tasks: dict[str, int] = {}
        self.features: dict[str, Any] | None = None
        self.stats: dict[str, list] = {}
        self.fps: float | None = None
        self.episode_index = self.frame_index = 0

    def part_file(self, k: int) -> Path:
        return self.out / "meta" / "export_parts" / f"{k:06d}.json"

    def resume(self, k: int) -> None:
        """Take task ``k``'s totals from the files an earlier run finished."""
        import pandas as pd

        done = pd.read_parquet(self.out / EPISODES_PATH.format(**_chunk_file(k)))
        part = json.loads(self.part_file(k).read_text())
        self.features, self.fps = part["features"], part["fps"]
        for t in part["tasks"]:
            self.tasks.setdefault(t, len(self.tasks))
        for key, s in part["stats"].items():
            self.stats.setdefault(key, []).append(s)
        self.episode_index += len(done)
        self.frame_index += int(done["length"].sum())

    def check(self, ref: EpisodeRef, ep: dict[str, Any]) -> int:
        """The episode's length, after checking it against itself and the episodes before it."""
        self.fps = float(ep[keys.FPS]) if self.fps is None else self.fps
        if abs(float(ep[keys.FPS]) - self.fps) > 1e-6:
            raise DataError(f"{ref.name} is at {ep[keys.FPS]} fps, the dataset's earlier episodes at {self.fps}")
        lengths = {f"images/{v}": len(x) for v, x in ep[keys.IMAGES].items()}
        lengths |= {k: len(ep[k]) for k in (keys.PROPRIO, keys.ACTIONS) if k in ep}
        if len(set(lengths.values())) != 1:
            raise DataError(f"{ref.name}: streams differ in length: {lengths} (mismatched frame counts)")
        feats = _features(ep, self.fps, self.codec)
        if self.features is None:
            self.features = feats
        elif feats != self.features:
            raise DataError(f"{ref.name}: cameras, image size or state/action sizes differ from the first episode's")
        return next(iter(lengths.values()))

    def episode(self, ref, ep, where, writers, rows, stats) -> dict[str, Any]:
        """Add one episode's rows and frames; its record for the episodes file."""
        n = self.check(ref, ep)
        task_index = self.tasks.setdefault(ep[keys.INSTRUCTION], len(self.tasks))
        row = {
            "timestamp": (np.arange(n) / self.fps).astype(np.float32).tolist(),
            "frame_index": list(range(n)),
            "episode_index": [self.episode_index] * n,
            "index": list(range(self.frame_index, self.frame_index + n)),
            "task_index": [task_index] * n,
        }
        for key, name in ((keys.PROPRIO, "observation.state"), (keys.ACTIONS, "action")):
            if key in ep:
                row[name] = ep[key].astype(np.float32).tolist()
                stats.setdefault(name, []).append(_stats(ep[key]))
        record = {"episode_index": self.episode_index, "tasks": [ep[keys.INSTRUCTION]], "length": n}
        record |= {"data/chunk_index": where["chunk_index"], "data/file_index": where["file_index"]}
        record |= {"dataset_from_index": self.frame_index, "dataset_to_index": self.frame_index + n}
        for view, frames in ep[keys.IMAGES].items():
            key = IMAGE_PREFIX + view
            if key not in writers:
                path = self.out / VIDEO_PATH.format(video_key=key, **where)
                writers[key] = _VideoWriter(path, self.fps, frames.shape[1:3], self.codec, self.crf)
            w = writers[key]
            record |= {
                f"videos/{key}/chunk_index": where["chunk_index"],
                f"videos/{key}/file_index": where["file_index"],
            }
            record |= {f"videos/{key}/from_timestamp": w.count / self.fps}
            record |= {f"videos/{key}/to_timestamp": (w.count + n) / self.fps}
            w.write(frames)
            stats.setdefault(key, []).append(_stats(frames))
        record |= {"meta/episodes/chunk_index": where["chunk_index"], "meta/episodes/file_index": where["file_index"]}
        for c, values in row.items():
            rows.setdefault(c, []).extend(values)
        self.episode_index += 1
        self.frame_index += n
        return record

    def task(self, k: int, reader: EpisodeReader, refs: list[EpisodeRef], progress) -> None:
        """Write task ``k``: its data, video and episodes files, each atomically, the episodes file last."""
        import pandas as pd
        import pyarrow as pa
        import pyarrow.parquet as pq

        where = _chunk_file(k)
        rows: dict[str, list] = {}
        episodes, writers, stats = [], {}, {}
        try:
            for ref in refs:
                episodes.append(self.episode(ref, reader.load(ref), where, writers, rows, stats))
                if progress is not None:
                    progress.update(1)
        except BaseException:
            for w in writers.values():
                w.close(ok=False)
            raise
        for w in writers.values():
            w.close()
        with atomic_path(self.out / DATA_PATH.format(**where)) as tmp:
            pq.write_table(pa.table(rows), tmp)
        merged = {key: _merge_stats(parts) for key, parts in stats.items()}
        for key, s in merged.items():
            self.stats.setdefault(key, []).append(s)
        tasks = sorted({e["tasks"][0] for e in episodes})
        atomic_write_text(
            self.part_file(k), json.dumps({"features": self.features, "fps": self.fps, "tasks": tasks, "stats": merged})
        )
        with atomic_path(self.out / EPISODES_PATH.format(**where)) as tmp:  # last: it marks the task finished
            pd.DataFrame(episodes).to_parquet(tmp)

    def finish(self, robot_type: str) -> None:
        """tasks.parquet, stats.json, and info.json last: a folder is a dataset only once complete."""
        import pandas as pd

        if self.features is None:
            raise DataError("the reader has no episodes to export")
        meta = self.out / "meta"
        stats = {key: _merge_stats(parts) for key, parts in self.stats.items()}
        index = pd.Index(list(self.tasks), name="task")
        with atomic_path(meta / "tasks.parquet") as tmp:
            pd.DataFrame({"task_index": list(self.tasks.values())}, index=index).to_parquet(tmp)
        atomic_write_text(meta / "stats.json", json.dumps(stats, indent=2))
        fps = self.fps
        info = {
            "codebase_version": WRITTEN_VERSION,
            "robot_type": robot_type,
            "total_episodes": self.episode_index,
            "total_frames": self.frame_index,
            "total_tasks": len(self.tasks),
            "chunks_size": CHUNK_SIZE,
            "data_files_size_in_mb": 100,
            "video_files_size_in_mb": 200,
            "fps": int(round(fps)) if math.isclose(fps, round(fps)) else fps,
            "splits": {"train": f"0:{self.episode_index}"},
            "data_path": DATA_PATH,
            "video_path": VIDEO_PATH,
            "features": self.features,
        }
        atomic_write_text(meta / "info.json", json.dumps(info, indent=4))


def write_lerobot(
    reader: EpisodeReader,
    out_dir: str | os.PathLike,
    robot_type: str = "unknown",
    codec: str = "libsvtav1",
    crf: int = 30,
    settings: dict | None = None,
    progress=None,
) -> dict[str, Any]:
    """Every episode of ``reader`` as a v3.0 LeRobot dataset in ``out_dir``: cameras as
    ``observation.images.<view>`` (mp4, ``codec``), proprio as ``observation.state``, actions as
    ``action``, the instruction as the task. Task k of the reader (in ``refs`` order) is file k of
    the data, video and episodes folders; each is written atomically, the episodes file last, so a
    rerun skips the tasks whose episodes file exists and rewrites none of them. ``settings`` (what
    the export was made from) must match a rerun's, else it is refused."""
    _require_extra()
    out = Path(out_dir)
    settings_path = out / "meta" / "export_settings.json"
    settings = dict(settings or {}) | {"codec": codec, "crf": crf, "views": list(reader.views)}
    if settings_path.is_file():
        old = json.loads(settings_path.read_text())
        if old != settings:
            raise DataError(f"{out} holds an export made with other settings ({old}); use another out_dir")
    else:
        atomic_write_text(settings_path, json.dumps(settings, indent=2))
    by_task: dict[str, list[EpisodeRef]] = {}
    for ref in reader.refs():
        by_task.setdefault(ref.task, []).append(ref)
    export, written = _Export(out, codec, crf), 0
    for k, refs in enumerate(by_task.values()):
        if (out / EPISODES_PATH.format(**_chunk_file(k))).is_file():  # finished by an earlier run
            export.resume(k)
            if progress is not None:
                progress.update(len(refs))
            continue
        export.task(k, reader, refs, progress)
        written += 1
    export.finish(robot_type)
    return {
        "out_dir": str(out),
        "episodes": export.episode_index,
        "frames": export.frame_index,
        "tasks": len(by_task),
        "tasks_written": written,
        "tasks_skipped": len(by_task) - written,
    }


def _features(ep: dict[str, Any], fps: float, codec: str) -> dict[str, Any]:
    """info.json's features of an exported episode (lerobot's names and defaults)."""
    feats: dict[str, Any] = {}
    for view, frames in ep[keys.IMAGES].items():
        h, w = frames.shape[1:3]
        feats[IMAGE_PREFIX + view] = {
            "dtype": "video",
            "shape": [h, w, 3],
            "names": ["height", "width", "channels"],
            "info": {
                "video.height": h,
                "video.width": w,
                "video.codec": "av1" if codec == "libsvtav1" else codec,
                "video.pix_fmt": "yuv420p",
                "video.is_depth_map": False,
                "video.fps": int(round(fps)),
                "video.channels": 3,
                "has_audio": False,
            },
        }
    for key, name in ((keys.PROPRIO, "observation.state"), (keys.ACTIONS, "action")):
        if key in ep:
            feats[name] = {"dtype": "float32", "shape": [int(ep[key].shape[1])], "names": None}
    for name, dtype in (
        ("timestamp", "float32"),
        ("frame_index", "int64"),
        ("episode_index", "int64"),
        ("index", "int64"),
        ("task_index", "int64"),
    ):
        feats[name] = {"dtype": dtype, "shape": [1], "names": None}
    return feats
