"""The on-disk layouts: Meta-World demo files written by ``generate_dataset`` (read with h5py and
with ``MetaWorldReader``) and track files (ours and the authors').

Shape legend: t - frames, h - horizon, n - points, b - bodies, H W - image size.
"""

from __future__ import annotations

import json
from importlib import metadata

import h5py
import numpy as np
import pytest

from amplify_wm.data import keys
from amplify_wm.data.metaworld import SIM, MetaWorldReader
from amplify_wm.data.reader import DataError
from amplify_wm.tracks.io import read_track_attrs, read_tracks, write_tracks

TASKS = ["button-press", "door-open"]  # conftest's mw_data, in this order
CAMERAS = ["corner", "corner2"]


def _str(v) -> str:
    return v.decode() if isinstance(v, bytes) else str(v)


# ---------------------------------------------------------------------- demo files, raw h5py


@pytest.mark.parametrize("task_index, task", list(enumerate(TASKS)))
def test_demo_layout_on_disk(mw_data, task_index, task):
    path = mw_data / f"{task}.hdf5"
    assert path.is_file()
    assert not list(mw_data.glob("*.partial"))
    with h5py.File(path, "r") as f:
        data = f["data"]
        assert [k for k in data.keys()] == ["demo_0"]
        demo = data["demo_0"]
        actions = demo["actions"]
        t = actions.shape[0]
        assert t > 1
        for cam in CAMERAS:
            rgb = demo[f"obs/{cam}_rgb"]
            assert rgb.dtype == np.uint8 and rgb.shape == (t, 128, 128, 3), cam
            frames = rgb[()]
            assert frames.std() > 0  # rendered, not blank
            assert np.abs(frames[-1].astype(int) - frames[0]).mean() > 0.1  # the scene changes over the demo
        proprio = demo["obs/proprio"]
        assert proprio.dtype == np.float32 and proprio.shape == (t, 4)
        assert actions.dtype == np.float32 and actions.shape == (t, 4)
        a = actions[()]
        assert np.isfinite(a).all() and a.min() >= -1.0 and a.max() <= 1.0
        assert np.isfinite(proprio[()]).all()

        # Demo attrs: episode k of task j uses seed  seed * 100000 + j * 1000 + k  (seed = 0).
        assert int(demo.attrs["seed"]) == task_index * 1000
        assert bool(demo.attrs["success"]) is True
        assert int(demo.attrs["num_samples"]) == t

        attrs = data.attrs
        assert isinstance(_str(attrs["instruction"]), str) and _str(attrs["instruction"]).strip()
        assert float(attrs["fps"]) == 20.0  # 80 Hz simulator / frame_stride 4
        assert int(attrs["frame_stride"]) == 4
        assert [_str(c) for c in attrs["cameras"]] == CAMERAS
        assert [int(x) for x in attrs["image_size"]] == [128, 128]
        assert _str(attrs["task"]) == task and _str(attrs["suite"]) == "metaworld"
        assert int(attrs["num_demos"]) == 1 and bool(attrs["has_sim"]) is True
        versions = json.loads(_str(attrs["simulator_versions"]))
        assert versions["mujoco"] == metadata.version("mujoco")
        assert versions["metaworld"] == metadata.version("metaworld")


def test_a_rerun_reports_every_task_file_not_only_its_own(tmp_path):
    """A rerun that adds a task reports the finished one from its file's record, so nothing an
    earlier run measured is lost from generation_report.json."""
    from amplify_wm.sim.record import MetaWorldDataConfig, generate_dataset

    cfg = MetaWorldDataConfig(
        out_dir=str(tmp_path / "mw"),
        tasks=["button-press"],
        episodes=1,
        record_sim=False,
        image_size=(32, 32),
        workers=1,
    )
    first = generate_dataset(cfg)
    cfg.tasks = ["button-press", "door-close"]
    again = generate_dataset(cfg)
    assert again["skipped"] == ["button-press"] and again["episodes_recorded"] == 1 and again["episodes"] == 2
    old, new = again["tasks"]["button-press"], again["tasks"]["door-close"]
    assert (old["recorded"], new["recorded"]) == ("earlier", "now")
    assert {k: old[k] for k in ("attempts", "successes", "kept")} == {
        k: first["tasks"]["button-press"][k] for k in ("attempts", "successes", "kept")
    }
    on_disk = json.loads((tmp_path / "mw" / "generation_report.json").read_text())
    assert set(on_disk["tasks"]) == {"button-press", "door-close"}
    attempts = old["attempts"] + new["attempts"]
    assert on_disk["expert_success_rate"] == pytest.approx((old["successes"] + new["successes"]) / attempts)


def test_a_task_out_of_the_experts_reach_is_skipped_and_listed_with_expert_failures_skip(tmp_path):
    """Many-task datasets keep every task whose expert succeeds: with ``expert_failures: skip`` a task
    that falls short gets no file and a tally, reported now and by every rerun, stops once its
    quota is out of reach, and is retried when the settings that decide its success change."""
    from amplify_wm.sim.record import MetaWorldDataConfig, generate_dataset

    out = tmp_path / "mw"
    # 8 simulator steps: the expert cannot press the button in time.
    cfg = MetaWorldDataConfig(
        out_dir=str(out),
        tasks=["button-press"],
        episodes=2,
        max_attempts=2,
        max_env_steps=8,
        record_sim=False,
        image_size=(32, 32),
        workers=1,
        expert_failures="skip",
    )
    first = generate_dataset(cfg)
    assert not (out / "button-press.hdf5").exists() and not list(out.glob("*.partial*"))
    rec = first["tasks"]["button-press"]
    # 4 tries at most; after 3 failures 2 demos are out of reach, so the 4th is not run.
    assert (rec["attempts"], rec["successes"], rec["kept"], rec["expert_failed"]) == (3, 0, 0, True)
    assert first["expert_failed"] == ["button-press"] and first["episodes"] == 0
    assert json.loads((out / "expert_failed/button-press.json").read_text())["attempts"] == 3
    # A rerun records nothing and still reports the task.
    again = generate_dataset(cfg)
    assert again["episodes_recorded"] == 0 and again["expert_failed"] == ["button-press"]
    assert again["tasks"]["button-press"]["recorded"] == "earlier"
    assert again["tasks"]["button-press"]["attempts"] == 3
    # The default, "error", stops with one line.
    with pytest.raises(DataError, match=r"button-press: the scripted expert succeeded in only 0 of 3 attempts"):
        generate_dataset(MetaWorldDataConfig(**{**cfg.__dict__, "expert_failures": "error"}))
    # Episodes long enough to succeed: the old tally does not apply, the task is recorded, its tally removed.
    cfg.max_env_steps = 500
    done = generate_dataset(cfg)
    assert done["expert_failed"] == [] and done["tasks"]["button-press"]["kept"] == 2
    assert (out / "button-press.hdf5").is_file() and not (out / "expert_failed/button-press.json").exists()
    with pytest.raises(ValueError, match="expert_failures must be 'error' or 'skip'"):
        MetaWorldDataConfig(expert_failures="ignore")


def test_play_data_perturbs_the_experts_actions_reproducibly(tmp_path):
    """``action_noise``: the executed (and recorded) actions are the expert's plus seeded noise,
    within [-1, 1]; the same config gives the same file; the noise is part of the file's settings."""
    from amplify_wm.sim.record import MetaWorldDataConfig, generate_dataset

    def make(name, noise):
        cfg = MetaWorldDataConfig(
            out_dir=str(tmp_path / name),
            tasks=["button-press"],
            episodes=1,
            keep_failed=True,
            max_env_steps=80,
            record_sim=False,
            image_size=(32, 32),
            workers=1,
            action_noise=noise,
        )
        generate_dataset(cfg)
        with h5py.File(tmp_path / name / "button-press.hdf5", "r") as f:
            return (
                cfg,
                f["data/demo_0/actions"][()],
                f["data/demo_0/obs/proprio"][()],
                float(f["data"].attrs["action_noise"]),
            )

    _, clean, clean_proprio, attr0 = make("expert", 0.0)
    cfg, play, play_proprio, attr = make("play", 0.3)
    _, again, _, _ = make("play_again", 0.3)
    assert (attr0, attr) == (0.0, 0.3)
    assert np.abs(play).max() <= 1.0 and not np.allclose(play[0], clean[0])
    assert not np.allclose(play_proprio[5:], clean_proprio[5:])  # the perturbed actions were executed
    np.testing.assert_array_equal(play, again)
    with pytest.raises(DataError, match="made with other settings"):
        generate_dataset(MetaWorldDataConfig(**{**cfg.__dict__, "action_noise": 0.1}))
    with pytest.raises(ValueError, match="action_noise must be >= 0"):
        MetaWorldDataConfig(action_noise=-0.1)


def test_instructions_differ_between_tasks(mw_data):
    texts = set()
    for task in TASKS:
        with h5py.File(mw_data / f"{task}.hdf5", "r") as f:
            texts.add(_str(f["data"].attrs["instruction"]))
    assert len(texts) == len(TASKS)


def test_resolved_data_config_is_saved_next_to_the_files(mw_data):
    from amplify_wm.config import load_config
    from amplify_wm.sim.record import MetaWorldDataConfig

    cfg = load_config(MetaWorldDataConfig, mw_data / "data_config.yaml")
    assert cfg.tasks == TASKS and cfg.cameras == CAMERAS and cfg.episodes == 1


# ---------------------------------------------------------------------- demo files, reader


def test_reader_output_equals_the_file(mw_data):
    reader = MetaWorldReader(mw_data)
    assert reader.views == tuple(CAMERAS)
    refs = reader.refs()
    assert [(r.suite, r.task, r.index) for r in refs] == [("metaworld", t, 0) for t in TASKS]
    for ref in refs:
        ep = reader.load(ref)
        assert set(ep) == {keys.IMAGES, keys.PROPRIO, keys.ACTIONS, keys.INSTRUCTION, keys.FPS, keys.EPISODE_ID}
        assert SIM not in ep  # only on request
        with h5py.File(ref.path, "r") as f:
            demo = f["data/demo_0"]
            assert set(ep[keys.IMAGES]) == set(CAMERAS)
            for cam in CAMERAS:
                np.testing.assert_array_equal(ep[keys.IMAGES][cam], demo[f"obs/{cam}_rgb"][()])
                assert ep[keys.IMAGES][cam].dtype == np.uint8
            np.testing.assert_array_equal(ep[keys.PROPRIO], demo["obs/proprio"][()])
            np.testing.assert_array_equal(ep[keys.ACTIONS], demo["actions"][()])
            assert ep[keys.INSTRUCTION] == _str(f["data"].attrs["instruction"])
        assert ep[keys.FPS] == 20.0
        assert ep[keys.EPISODE_ID] == ref
        attrs = reader.attrs(ref)
        assert bool(attrs["success"]) and int(attrs["frame_stride"]) == 4
    reader.close()


def test_reader_views_and_tasks_select(mw_data):
    reader = MetaWorldReader(mw_data, views=["corner2"], tasks=["door-open"])
    (ref,) = reader.refs()
    assert ref.task == "door-open"
    assert list(reader.load(ref)[keys.IMAGES]) == ["corner2"]
    reader.close()
    with pytest.raises(DataError, match="cornr"):
        MetaWorldReader(mw_data, views=["cornr"])
    with pytest.raises(DataError, match="hammer"):
        MetaWorldReader(mw_data, tasks=["hammer"])


def test_reader_sim_state_shapes(mw_data):
    reader = MetaWorldReader(mw_data)
    for ref in reader.refs():
        ep = reader.load(ref, with_sim=True)
        t = ep[keys.ACTIONS].shape[0]
        sim = ep[SIM]
        xpos, xmat = sim["body_xpos"], sim["body_xmat"]
        b = xpos.shape[1]
        assert b > 1
        assert xpos.shape == (t, b, 3) and xmat.shape == (t, b, 3, 3)
        # Body rotations are rotations.
        np.testing.assert_allclose(
            np.einsum("tbij,tbkj->tbik", xmat, xmat), np.broadcast_to(np.eye(3), xmat.shape), atol=1e-6
        )
        assert set(sim["cameras"]) == set(CAMERAS)
        for cam, c in sim["cameras"].items():
            assert c["depth"].shape == (t, 128, 128) and c["depth"].dtype == np.float32, cam
            assert c["body_id"].shape == (t, 128, 128) and c["body_id"].dtype == np.int16, cam
            assert c["cam_pos"].shape == (t, 3) and c["cam_mat"].shape == (t, 3, 3), cam
            assert isinstance(c["fovy"], float) and 0 < c["fovy"] < 180
            assert isinstance(c["flipped"], bool)
            assert (c["depth"] > 0).all() and np.isfinite(c["depth"]).all()
            ids = c["body_id"]
            assert ids.min() >= -1 and ids.max() < b
            assert len(np.unique(ids)) > 2  # several bodies are in view
            np.testing.assert_allclose(
                c["cam_mat"] @ c["cam_mat"].transpose(0, 2, 1),
                np.broadcast_to(np.eye(3), c["cam_mat"].shape),
                atol=1e-6,
            )
    reader.close()


# ---------------------------------------------------------------------- track files


def test_write_read_tracks_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    size = (96, 128)  # (H, W), non-square so a row/col swap shows
    t, h, n = 3, 4, 5
    rc = np.stack([rng.uniform(0, size[0], (t, h, n)), rng.uniform(0, size[1], (t, h, n))], -1).astype(np.float32)
    rc[0, 0, 0] = (0.0, 0.0)  # top-left corner    -> (-1, -1)
    rc[0, 0, 1] = (48.0, 64.0)  # centre           -> (0, 0)
    rc[0, 0, 2] = (96.0, 32.0)  # bottom, left quarter -> (1, -0.5)
    vis = rng.random((t, h, n)) > 0.5
    path = tmp_path / "metaworld" / "door-open_demo" / "demo_0.hdf5"
    write_tracks(
        path,
        {"corner": (rc, vis), "corner2": (rc[..., :] * 0.5, ~vis)},
        {"tracker": "opencv", "image_size": list(size), "sig": {"a": 1}},
    )
    assert not list(tmp_path.rglob("*.partial"))

    # On disk: the reference layout, (x, y) pixels.
    with h5py.File(path, "r") as f:
        assert sorted(f["root"].keys()) == ["corner", "corner2"]
        xy = f["root/corner/tracks"][()]
        assert xy.dtype == np.float32 and xy.shape == (t, h, n, 2)
        np.testing.assert_array_equal(xy[..., 0], rc[..., 1])  # x = col
        np.testing.assert_array_equal(xy[..., 1], rc[..., 0])  # y = row
        assert f["root/corner/vis"].shape == (t, h, n)
    attrs = read_track_attrs(path)
    assert _str(attrs["tracker"]) == "opencv" and json.loads(_str(attrs["sig"])) == {"a": 1}

    # Read back: normalised (row, col) = (pixel - size/2) / (size/2), vis bool.
    out = read_tracks(path)
    assert sorted(out) == ["corner", "corner2"]
    norm, vis_back = out["corner"]
    np.testing.assert_allclose(norm[0, 0, :3], [[-1, -1], [0, 0], [1, -0.5]], atol=1e-6)
    expected = (rc - np.array(size, np.float32) / 2) / (np.array(size, np.float32) / 2)
    np.testing.assert_allclose(norm, expected, atol=1e-6)
    assert vis_back.dtype == bool
    np.testing.assert_array_equal(vis_back, vis)
    np.testing.assert_array_equal(out["corner2"][1], ~vis)

    only = read_tracks(path, views=["corner2"], image_size=size)
    assert list(only) == ["corner2"]
    with pytest.raises(DataError, match="image size"):
        read_tracks(path, image_size=(128, 128))
    with pytest.raises(DataError, match="cornr"):
        read_tracks(path, views=["cornr"])


def _authors_file(path, t=5, h=16, n=400):
    """A track file as the authors' preprocessing writes it: no attributes of ours."""
    rng = np.random.default_rng(1)
    xy = rng.uniform(0, 128, (t, h, n, 2)).astype(np.float32)
    vis = (rng.random((t, h, n)) > 0.3).astype(np.float32)
    with h5py.File(path, "w") as f:
        g = f.create_group("root/agentview")
        g["tracks"] = xy
        g["vis"] = vis
    return xy, vis


def test_authors_track_file_reads_with_image_size(tmp_path):
    path = tmp_path / "demo_0.hdf5"
    xy, vis = _authors_file(path)
    out = read_tracks(path, image_size=(128, 128))
    norm, vis_back = out["agentview"]
    assert norm.shape == (5, 16, 400, 2)
    # The authors' grid is column-major (their point c * 20 + r is our r * 20 + c) and their
    # pixels have centres at integers (ours = theirs + 0.5).
    ours = np.arange(400).reshape(20, 20)  # ours[r, c] = r * 20 + c
    theirs = ours.T.ravel()  # the authors' index of our point k
    np.testing.assert_allclose(norm[..., 0], np.clip((xy[..., theirs, 1] + 0.5) / 64 - 1, -1, 1), atol=1e-6)  # row = y
    np.testing.assert_allclose(norm[..., 1], np.clip((xy[..., theirs, 0] + 0.5) / 64 - 1, -1, 1), atol=1e-6)  # col = x
    np.testing.assert_array_equal(vis_back, vis[..., theirs] > 0.5)


def test_authors_track_file_without_image_size_is_a_clear_error(tmp_path):
    path = tmp_path / "demo_0.hdf5"
    _authors_file(path)
    with pytest.raises(DataError, match=r"demo_0\.hdf5.*image_size"):
        read_tracks(path)


def test_track_file_with_wrong_shapes_or_not_a_track_file(tmp_path):
    path = tmp_path / "bad.hdf5"
    with h5py.File(path, "w") as f:
        f["root/agentview/tracks"] = np.zeros((5, 16, 400, 3), np.float32)  # (x, y, z)?
        f["root/agentview/vis"] = np.zeros((5, 16, 400), np.float32)
    with pytest.raises(DataError, match=r"agentview tracks \(5, 16, 400, 3\)"):
        read_tracks(path, image_size=(128, 128))
    other = tmp_path / "other.hdf5"
    with h5py.File(other, "w") as f:
        f["data"] = np.zeros(3)
    with pytest.raises(DataError, match="missing key 'root'"):
        read_tracks(other, image_size=(128, 128))
