"""LeRobot datasets: our reader on both layouts in use (v2.1 and v3.0), our v3.0 export, its resume,
the one-line errors; and both directions against the `lerobot` package itself (its dataset library,
which `bash scripts/setup.sh lerobot` installs beside ours: see the module docstring of
amplify_wm.data.lerobot)."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.usefixtures("lerobot_format")

FPS = 20


def _episodes(n_frames=(6, 9), size=(16, 24), seed=0):
    """Two episodes of smooth frames (video codecs keep them to a few grey levels), state and actions."""
    rng = np.random.default_rng(seed)
    out = []
    for i, n in enumerate(n_frames):
        rows, cols = np.mgrid[: size[0], : size[1]]
        frames = np.stack(
            [np.stack([rows * 8 + 4 * t, cols * 8, np.full_like(rows, 60 * i + 10 * t)], -1) for t in range(n)]
        )
        out.append(
            {
                "frames": np.clip(frames, 0, 255).astype(np.uint8),
                "state": rng.normal(size=(n, 9)).astype(np.float32),
                "action": rng.uniform(-1, 1, (n, 7)).astype(np.float32),
                "task": f"put the {'red' if i == 0 else 'blue'} block in the bowl",
            }
        )
    return out


def write_v21(root, episodes, key="observation.images.agentview", image_dtype="video"):
    """A v2.1 dataset as lerobot 0.3 wrote it: one parquet (and one mp4 per camera) per episode."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from amplify_wm.data.lerobot import _VideoWriter

    h, w = episodes[0]["frames"].shape[1:3]
    tasks = sorted({e["task"] for e in episodes})
    features = {
        key: {"dtype": image_dtype, "shape": [h, w, 3], "names": ["height", "width", "channels"]},
        "observation.state": {"dtype": "float32", "shape": [9], "names": None},
        "action": {"dtype": "float32", "shape": [7], "names": None},
    }
    for name in ("timestamp", "frame_index", "episode_index", "index", "task_index"):
        features[name] = {"dtype": "float32" if name == "timestamp" else "int64", "shape": [1], "names": None}
    (root / "meta").mkdir(parents=True)
    info = {
        "codebase_version": "v2.1",
        "robot_type": "panda",
        "total_episodes": len(episodes),
        "total_frames": sum(len(e["frames"]) for e in episodes),
        "total_tasks": len(tasks),
        "total_videos": len(episodes) if image_dtype == "video" else 0,
        "total_chunks": 1,
        "chunks_size": 1000,
        "fps": FPS,
        "splits": {"train": f"0:{len(episodes)}"},
        "data_path": "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet",
        "video_path": "videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4",
        "features": features,
    }
    (root / "meta" / "info.json").write_text(json.dumps(info))
    lines, index = [], 0
    for i, e in enumerate(episodes):
        n = len(e["frames"])
        lines.append(json.dumps({"episode_index": i, "tasks": [e["task"]], "length": n}))
        columns = {
            "observation.state": e["state"].tolist(),
            "action": e["action"].tolist(),
            "timestamp": (np.arange(n) / FPS).astype(np.float32).tolist(),
            "frame_index": list(range(n)),
            "episode_index": [i] * n,
            "index": list(range(index, index + n)),
            "task_index": [tasks.index(e["task"])] * n,
        }
        if image_dtype == "image":
            import cv2

            columns[key] = [
                {"bytes": cv2.imencode(".png", f[..., ::-1])[1].tobytes(), "path": None} for f in e["frames"]
            ]
        else:
            video = root / info["video_path"].format(episode_chunk=0, video_key=key, episode_index=i)
            writer = _VideoWriter(video, FPS, (h, w), "libsvtav1", 20)
            writer.write(e["frames"])
            writer.close()
        path = root / info["data_path"].format(episode_chunk=0, episode_index=i)
        path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(pa.table(columns), path)
        index += n
    (root / "meta" / "episodes.jsonl").write_text("\n".join(lines) + "\n")
    (root / "meta" / "tasks.jsonl").write_text(
        "\n".join(json.dumps({"task_index": k, "task": t}) for k, t in enumerate(tasks)) + "\n"
    )
    stats = [{"episode_index": i, "stats": {}} for i in range(len(episodes))]
    (root / "meta" / "episodes_stats.jsonl").write_text("\n".join(json.dumps(s) for s in stats) + "\n")


def _check_read(reader, episodes, lossless: bool):
    from amplify_wm.data import keys

    refs = reader.refs()
    assert [r.index for r in refs] == list(range(len(episodes)))
    assert [r.task for r in refs] == ["put_the_red_block_in_the_bowl", "put_the_blue_block_in_the_bowl"]
    for ref, e in zip(refs, episodes):
        ep = reader.load(ref)
        assert ep[keys.INSTRUCTION] == e["task"] and ep[keys.FPS] == FPS
        np.testing.assert_array_equal(ep[keys.PROPRIO], e["state"])
        np.testing.assert_array_equal(ep[keys.ACTIONS], e["action"])
        frames = ep[keys.IMAGES]["agentview"]
        assert frames.shape == e["frames"].shape and frames.dtype == np.uint8
        err = np.abs(frames.astype(float) - e["frames"]).mean()
        assert err == 0 if lossless else err < 4, err  # AV1 is lossy: a few grey levels
        np.testing.assert_array_equal(reader.low_dim(ref)[keys.ACTIONS], e["action"])


@pytest.mark.parametrize("image_dtype", ["video", "image"])
def test_the_v21_layout_reads(tmp_path, image_dtype):
    from amplify_wm.data.lerobot import LeRobotReader

    episodes = _episodes()
    write_v21(tmp_path / "ds", episodes, image_dtype=image_dtype)
    reader = LeRobotReader(tmp_path / "ds")
    assert reader.views == ("agentview",) and reader.suite == "ds"
    _check_read(reader, episodes, lossless=image_dtype == "image")
    resized = LeRobotReader(tmp_path / "ds", image_size=(8, 12), tasks=["put_the_blue_block_in_the_bowl"])
    (ref,) = resized.refs()
    assert resized.load(ref)["images"]["agentview"].shape == (9, 8, 12, 3)


def test_our_export_is_a_v30_dataset_that_reads_back(tmp_path):
    from amplify_wm.data.lerobot import LeRobotReader, write_lerobot

    episodes = _episodes()
    write_v21(tmp_path / "v21", episodes)
    source = LeRobotReader(tmp_path / "v21")
    report = write_lerobot(source, tmp_path / "v30", robot_type="panda", crf=20)
    assert report == {
        "out_dir": str(tmp_path / "v30"),
        "episodes": 2,
        "frames": 15,
        "tasks": 2,
        "tasks_written": 2,
        "tasks_skipped": 0,
    }
    info = json.loads((tmp_path / "v30" / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["total_frames"] == 15 and info["fps"] == FPS
    _check_read(LeRobotReader(tmp_path / "v30"), episodes, lossless=False)
    stats = json.loads((tmp_path / "v30" / "meta" / "stats.json").read_text())
    all_actions = np.concatenate([e["action"] for e in episodes])
    np.testing.assert_allclose(stats["action"]["mean"], all_actions.mean(0), atol=1e-6)
    np.testing.assert_allclose(stats["action"]["std"], all_actions.std(0), atol=1e-6)


def test_a_killed_export_resumes_without_rewriting_finished_tasks(tmp_path):
    from amplify_wm.data.lerobot import EPISODES_PATH, LeRobotReader, write_lerobot
    from amplify_wm.data.reader import DataError

    write_v21(tmp_path / "v21", _episodes())
    source = LeRobotReader(tmp_path / "v21")
    out = tmp_path / "v30"
    write_lerobot(source, out, settings={"from": "v21"})
    first = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and "file-000" in p.name}
    complete = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    # A run killed in task 1: its episodes file (written last) and info.json never appeared.
    (out / EPISODES_PATH.format(chunk_index=0, file_index=1)).unlink()
    (out / "meta" / "info.json").unlink()
    report = write_lerobot(source, out, settings={"from": "v21"})
    assert (report["tasks_written"], report["tasks_skipped"]) == (1, 1)
    assert all(p.stat().st_mtime_ns == t for p, t in first.items())  # task 0's files untouched
    again = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert again.keys() == complete.keys()
    for name in ("meta/info.json", "meta/stats.json"):
        assert json.loads(again[Path(name)]) == json.loads(complete[Path(name)])
    with pytest.raises(DataError, match="made with other settings"):
        write_lerobot(source, out, settings={"from": "elsewhere"})
    assert not list(out.rglob("*.partial"))


def test_bad_datasets_get_one_line_errors(tmp_path):
    from amplify_wm.data.lerobot import LeRobotReader
    from amplify_wm.data.reader import DataError

    with pytest.raises(DataError, match="is not a LeRobot dataset: no meta/info.json"):
        LeRobotReader(tmp_path)
    write_v21(tmp_path / "ds", _episodes())
    info_path = tmp_path / "ds" / "meta" / "info.json"
    info = json.loads(info_path.read_text())
    with pytest.raises(DataError, match=r"no camera 'wrist' \(feature 'observation.images.wrist'\); its cameras"):
        LeRobotReader(tmp_path / "ds", views=["wrist"])
    with pytest.raises(DataError, match=r"no episodes of task\(s\) \['stack_cups'\]"):
        LeRobotReader(tmp_path / "ds", tasks=["stack_cups"])
    info_path.write_text(json.dumps(info | {"codebase_version": "v1.6"}))
    with pytest.raises(DataError, match="LeRobot dataset version 'v1.6' is not read here; it reads v2.0, v2.1, v3.0"):
        LeRobotReader(tmp_path / "ds")
    info_path.write_text(json.dumps(info))
    # Metadata that says an episode is longer than its rows and its video.
    episodes = tmp_path / "ds" / "meta" / "episodes.jsonl"
    lines = episodes.read_text().splitlines()
    lines[0] = json.dumps(json.loads(lines[0]) | {"length": 7})
    episodes.write_text("\n".join(lines) + "\n")
    reader = LeRobotReader(tmp_path / "ds")
    with pytest.raises(DataError, match="episode 0 has 6 rows, its metadata says 7 frames"):
        reader.load(reader.refs()[0])
    with pytest.raises(DataError, match="6 frames from 0.000 s, but the episode has 7"):
        reader.frames(reader.refs()[0], "agentview", 0)


def test_an_action_free_dataset_has_no_proprio_or_actions(tmp_path):
    from amplify_wm.data import keys
    from amplify_wm.data.lerobot import LeRobotReader

    write_v21(tmp_path / "ds", _episodes())
    reader = LeRobotReader(tmp_path / "ds", state_key="observation.joints", action_key="actions")
    ep = reader.load(reader.refs()[0])
    assert keys.PROPRIO not in ep and keys.ACTIONS not in ep and reader.low_dim(reader.refs()[0]) == {}


def test_export_of_our_metaworld_demos_through_the_command(tmp_path, mw_data):
    from amplify_wm.cli import main
    from amplify_wm.data import keys
    from amplify_wm.data.lerobot import LeRobotReader
    from amplify_wm.data.metaworld import MetaWorldReader

    out = tmp_path / "mw_lerobot"
    assert main(["export", "lerobot", "--source", "metaworld", "--data", str(mw_data), "--out_dir", str(out)]) == 0
    ours, theirs = MetaWorldReader(mw_data), LeRobotReader(out)
    assert json.loads((out / "meta" / "info.json").read_text())["robot_type"] == "sawyer"
    assert len(theirs.refs()) == len(ours.refs()) and theirs.views == ours.views
    for a, b in zip(ours.refs(), theirs.refs()):
        x, y = ours.load(a), theirs.load(b)
        assert x[keys.INSTRUCTION] == y[keys.INSTRUCTION]
        np.testing.assert_array_equal(x[keys.ACTIONS], y[keys.ACTIONS])
        np.testing.assert_array_equal(x[keys.PROPRIO], y[keys.PROPRIO])
        for v in ours.views:
            assert np.abs(x[keys.IMAGES][v].astype(float) - y[keys.IMAGES][v]).mean() < 4


# ---------------------------------------------------------------------- the lerobot package itself
@pytest.fixture
def lerobot_home(tmp_path, monkeypatch, lerobot_package):
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setenv("HF_LEROBOT_HOME", str(tmp_path / "hf_lerobot"))
    return tmp_path


def test_a_dataset_lerobot_creates_reads_here(lerobot_home):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from amplify_wm.data.lerobot import LeRobotReader

    episodes = _episodes()
    h, w = episodes[0]["frames"].shape[1:3]
    features = {
        "observation.images.agentview": {
            "dtype": "video",
            "shape": (h, w, 3),
            "names": ["height", "width", "channels"],
        },
        "observation.state": {"dtype": "float32", "shape": (9,), "names": None},
        "action": {"dtype": "float32", "shape": (7,), "names": None},
    }
    root = lerobot_home / "made_by_lerobot"
    ds = LeRobotDataset.create("local/made_by_lerobot", fps=FPS, root=root, features=features, use_videos=True)
    for e in episodes:
        for t in range(len(e["frames"])):
            frame = {"observation.images.agentview": e["frames"][t], "observation.state": e["state"][t]}
            ds.add_frame(frame | {"action": e["action"][t], "task": e["task"]})
        ds.save_episode()
    ds.finalize()
    assert json.loads((root / "meta" / "info.json").read_text())["codebase_version"] == "v3.0"
    _check_read(LeRobotReader(root), episodes, lossless=False)


def test_lerobot_loads_our_export(lerobot_home, mw_data):
    import av
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from amplify_wm.data import keys
    from amplify_wm.data.lerobot import write_lerobot
    from amplify_wm.data.metaworld import MetaWorldReader

    ours = MetaWorldReader(mw_data)
    root = lerobot_home / "ours"
    write_lerobot(ours, root, robot_type="sawyer")
    ds = LeRobotDataset("local/ours", root=root)
    refs = ours.refs()
    assert ds.num_episodes == len(refs) and len(ds) == sum(len(ours.low_dim(r)[keys.ACTIONS]) for r in refs)
    assert sorted(ds.meta.tasks.index) == sorted({ours.instruction(r) for r in refs})
    start = 0
    for i, ref in enumerate(refs):
        low = ours.low_dim(ref)
        n = len(low[keys.ACTIONS])
        rows = ds.hf_dataset.select(range(start, start + n))
        np.testing.assert_array_equal(np.stack([np.asarray(a) for a in rows["action"]]), low[keys.ACTIONS])
        np.testing.assert_array_equal(np.stack([np.asarray(s) for s in rows["observation.state"]]), low[keys.PROPRIO])
        assert [int(x) for x in rows["episode_index"]] == [i] * n
        # lerobot's video decoding goes through torchvision.io.VideoReader, which torchvision >= 0.22
        # no longer has: its own path and timestamps decoded with PyAV, lerobot's other decoder.
        view = ours.views[0]
        key = f"observation.images.{view}"
        path = root / ds.meta.get_video_file_path(i, key)
        t0 = float(ds.meta.episodes[i][f"videos/{key}/from_timestamp"])
        with av.open(str(path)) as c:
            frames = [
                f.to_ndarray(format="rgb24") for f in c.decode(video=0) if t0 - 1e-3 <= f.time < t0 + n / FPS - 1e-3
            ]
        assert len(frames) == n
        assert np.abs(np.stack(frames).astype(float) - ours.load(ref)[keys.IMAGES][view]).mean() < 4
        start += n


def test_lerobots_own_converter_takes_our_v21_layout_to_the_same_episodes(lerobot_home):
    """Our v2.1 fixture is what lerobot calls v2.1: its converter to v3.0 accepts it, and the v3.0
    result reads here as the v2.1 original does."""
    from lerobot.datasets.v30.convert_dataset_v21_to_v30 import convert_dataset

    from amplify_wm.data.lerobot import LeRobotReader

    episodes = _episodes()
    write_v21(lerobot_home / "local" / "v21", episodes)
    before = LeRobotReader(lerobot_home / "local" / "v21")
    old = {r.index: before.load(r) for r in before.refs()}
    shutil.copytree(lerobot_home / "local" / "v21", lerobot_home / "local" / "v21_copy")
    convert_dataset("local/v21", root=lerobot_home, push_to_hub=False)
    after = LeRobotReader(lerobot_home / "local" / "v21")
    assert after.version == "v3.0"
    for ref in after.refs():
        new = after.load(ref)
        np.testing.assert_array_equal(new["actions"], old[ref.index]["actions"])
        np.testing.assert_array_equal(new["images"]["agentview"], old[ref.index]["images"]["agentview"])
    assert os.path.isdir(lerobot_home / "local" / "v21_copy")
