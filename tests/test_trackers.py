"""Tracker behaviour: sim geometry, opencv on a synthetic translation, spline resampling, resume."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import cv2
import numpy as np
import pytest

from amplify_wm.data.metaworld import MetaWorldReader
from amplify_wm.tracks.grid import grid_points, resample_horizon, unnormalise, windows_with_padding
from amplify_wm.tracks.io import read_tracks, track_path
from amplify_wm.tracks.opencv import OpenCVTracker
from amplify_wm.tracks.preprocess import TracksConfig, run_tracks
from amplify_wm.tracks.sim import SimTracker, project, unproject

SIZE = (128, 128)
QUERIES = unnormalise(grid_points(20), SIZE)  # (400 2) (row, col) pixels


@pytest.fixture(scope="module")
def sim_tracks(mw_data):
    reader = MetaWorldReader(mw_data)
    out = []
    for ref in reader.refs():
        ep = reader.load(ref, with_sim=True)
        for view in reader.views:
            rc, vis = SimTracker().track(ep, view, QUERIES, 16)
            out.append((ep["sim"]["cameras"][view], rc, vis))
    return out


def test_project_unproject_round_trip():
    rng = np.random.default_rng(0)
    mat, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    mat *= np.sign(np.linalg.det(mat))
    pos = rng.normal(size=3)
    for flipped in (False, True):
        rc = rng.uniform(0, 128, size=(50, 2))
        depth = rng.uniform(0.3, 3.0, size=50)
        world = unproject(rc, depth, pos, mat, 45.0, SIZE, flipped)
        rc2, depth2 = project(world, pos, mat, 45.0, SIZE, flipped)
        np.testing.assert_allclose(rc2, rc, atol=1e-6)
        np.testing.assert_allclose(depth2, depth, atol=1e-9)


def test_sim_grid_reprojects_onto_itself_at_t0(sim_tracks):
    for _, rc, vis in sim_tracks:
        np.testing.assert_allclose(rc[:, 0], np.broadcast_to(QUERIES, rc[:, 0].shape), atol=1e-3)
        assert vis[:, 0].all()


def test_sim_static_points_stay_put(sim_tracks):
    # Points on the world body (table, walls; cameras are fixed) must not move at all.
    checked = 0
    for cam, rc, _ in sim_tracks:
        pix = np.floor(QUERIES).astype(int)
        body = cam["body_id"][:, pix[:, 0], pix[:, 1]]  # (t n)
        static = body == 0
        moved = np.abs(rc - rc[:, :1]).max(axis=(1, 3))  # (t n)
        assert moved[static].max() < 1e-3
        checked += static.sum()
    assert checked > 1000


def test_sim_points_stay_on_their_body(sim_tracks):
    same, total, moving = 0, 0, 0
    for cam, rc, vis in sim_tracks:
        t_len = rc.shape[0]
        frames = windows_with_padding(t_len, 16)
        pix = np.floor(QUERIES).astype(int)
        body0 = cam["body_id"][:, pix[:, 0], pix[:, 1]]  # (t n)
        pr = np.clip(np.floor(rc[..., 0]).astype(int), 0, 127)
        pc = np.clip(np.floor(rc[..., 1]).astype(int), 0, 127)
        seen = cam["body_id"][np.broadcast_to(frames[:, :, None], pr.shape), pr, pc]  # (t h n)
        mask = vis & (body0[:, None, :] > 0)  # visible points on moving bodies
        same += (seen == body0[:, None, :])[mask].sum()
        total += mask.sum()
        moving += (np.abs(rc[:, -1] - rc[:, 0]).max(-1) > 2).sum()
    assert moving > 50, "the demos should contain moving points"
    assert same / total > 0.95


def test_sim_points_off_image_or_behind_a_moving_camera_stay_on_the_border():
    """A body flies at the camera and past it (an eye-in-hand camera's view of the table when the arm
    dives): its points leave the image and then go behind the camera, where a pinhole projection is
    a mirror image. The tracks stay on the image (its border), invisible, and a point behind the
    camera keeps its last position in front."""
    t_len, horizon = 4, 4
    cam_mat = np.broadcast_to(np.eye(3), (t_len, 3, 3))  # looking along -z
    xpos = np.zeros((t_len, 2, 3))
    xpos[:, 1, 2] = [0.0, 0.6, 0.9, 1.4]  # body 1 (a plane at z = -1 at frame 0) moves +z, past the camera
    sim = {
        "body_xpos": xpos,
        "body_xmat": np.broadcast_to(np.eye(3), (t_len, 2, 3, 3)).copy(),
        "cameras": {
            "cam": {
                "depth": np.ones((t_len, *SIZE), np.float32),
                "body_id": np.ones((t_len, *SIZE), np.int32),
                "fovy": 45.0,
                "flip_rows": False,
                "flip_cols": False,
                "cam_pos": np.zeros((t_len, 3)),
                "cam_mat": cam_mat,
            }
        },
    }
    rc, vis = SimTracker().track({"sim": sim}, "cam", QUERIES, horizon)
    first = rc[0]  # the window seeded at frame 0: depth 1 -> 0.4 -> 0.1 -> behind (-0.4)
    assert np.isfinite(rc).all() and rc.min() >= 0 and rc[..., 0].max() <= SIZE[0] and rc[..., 1].max() <= SIZE[1]
    np.testing.assert_allclose(first[0], QUERIES, atol=1e-3)
    corner = np.argmin(QUERIES.sum(-1))  # the grid's top-left point: pushed out to the top-left border
    np.testing.assert_allclose(first[2, corner], [0.0, 0.0])
    np.testing.assert_array_equal(first[3], first[2])  # behind the camera: held where it was in front
    assert not vis[0, 3].any() and vis[0, 0].all()


def _texture(size=160, seed=0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    img = cv2.GaussianBlur(rng.uniform(0, 255, (size, size)).astype(np.float32), (0, 0), 2.0)
    img = (img - img.min()) / (img.max() - img.min()) * 255
    return np.repeat(img[..., None], 3, axis=-1)


@pytest.mark.parametrize("method", ["dis", "lk"])
def test_opencv_tracks_synthetic_translation_within_1px(method):
    t_len, (dy, dx) = 20, (0.5, 0.8)  # pixels per frame
    base = _texture()
    frames = []
    for t in range(t_len):
        m = np.float32([[1, 0, dx * t - 16], [0, 1, dy * t - 16]])  # crop a moving 128 px window
        frames.append(cv2.warpAffine(base, m, SIZE[::-1], flags=cv2.INTER_LINEAR).astype(np.uint8))
    episode = {"images": {"cam": np.stack(frames)}}
    rc, vis = OpenCVTracker(method).track(episode, "cam", QUERIES, 16)
    steps = np.minimum(np.arange(t_len)[:, None] + np.arange(16)[None], t_len - 1) - np.arange(t_len)[:, None]
    expected = QUERIES[None, None] + steps[..., None, None] * np.array([dy, dx])  # (t h n 2)
    interior = (expected.min(-1) > 8) & (expected.max(-1) < 120)  # away from the border
    err = np.abs(rc - expected)[interior]
    assert err.max() < 1.0, f"max error {err.max():.3f} px"
    assert vis[interior].mean() > 0.95


def test_cubic_spline_resampling():
    # A track moving on a cubic in time is resampled exactly.
    t_src = np.linspace(0, 1, 4)
    t_dst = np.linspace(0, 1, 16)
    f = lambda t: 0.3 * t**3 - 0.2 * t + 0.1  # noqa: E731
    tracks = np.stack([f(t_src), -f(t_src)], -1)[:, None, :].astype(np.float64)  # (4 1 2)
    out = resample_horizon(tracks[None], 16)[0]
    np.testing.assert_allclose(out[:, 0, 0], f(t_dst), atol=1e-9)
    assert resample_horizon(tracks, 4) is tracks


def test_tracks_resume_after_a_killed_run(mw_data, tmp_path):
    out = tmp_path / "tracks"
    # 1. A run killed hard (os._exit) while tracking its second demo.
    script = textwrap.dedent(
        f"""
        import os
        from amplify_wm.tracks import opencv
        from amplify_wm.tracks.preprocess import TracksConfig, run_tracks
        real, calls = opencv.OpenCVTracker.track, []
        def dying(self, *a, **k):
            calls.append(1)
            if len(calls) > 2:  # demo 1 has two views: die inside demo 2
                os._exit(9)
            return real(self, *a, **k)
        opencv.OpenCVTracker.track = dying
        run_tracks(TracksConfig(data={str(mw_data)!r}, out_dir={str(out)!r}, tracker="opencv", workers=1))
        """
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, env={**os.environ})
    assert proc.returncode == 9, proc.stderr.decode()[-2000:]
    finished = sorted(out.rglob("demo_*.hdf5"))
    assert len(finished) == 1  # the first demo, complete
    # The killed demo may have left its temporary *.partial file: never under a final name.
    mtime = finished[0].stat().st_mtime_ns
    before = read_tracks(finished[0])

    # 2. The rerun skips the finished demo, tracks the other, and leaves no partial file.
    report = run_tracks(TracksConfig(data=str(mw_data), out_dir=str(out), tracker="opencv", workers=1))
    assert (report["tracked"], report["skipped"]) == (1, 1)
    assert finished[0].stat().st_mtime_ns == mtime
    assert list(out.rglob("*.partial")) == []
    reader = MetaWorldReader(mw_data)
    for ref in reader.refs():
        tracks = read_tracks(track_path(out, ref))
        assert set(tracks) == {"corner", "corner2"}
    after = read_tracks(finished[0])
    for view in before:
        np.testing.assert_array_equal(before[view][0], after[view][0])


def test_sharded_tracking_two_processes_give_the_files_of_one(mw_data, mw_tracks, tmp_path):
    """`tracks --shard k/n` (or torchrun's RANK / WORLD_SIZE): two processes at once, each writing only
    its own demos' files, give exactly one process's files; a finished file is never redone."""
    import h5py

    out = tmp_path / "sharded"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cli = [
        sys.executable,
        "-m",
        "amplify_wm.cli",
        "tracks",
        "--data",
        str(mw_data),
        "--out_dir",
        str(out),
        "--tracker",
        "sim",
        "--workers",
        "1",
    ]
    procs = [
        subprocess.Popen(cli + ["--shard", "0/2"], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE),
        subprocess.Popen(cli, env={**env, "RANK": "1", "WORLD_SIZE": "2"}, stderr=subprocess.PIPE),
    ]  # torchrun's rank 1
    for p in procs:
        assert p.wait(timeout=300) == 0, p.stderr.read().decode()[-2000:]
    import json

    report = json.loads(procs[0].stdout.read().decode())  # (rank 1 prints nothing, as every command there)
    assert (report["tracked"], report["skipped"], report["shard"]) == (1, 0, "0/2")  # its own half only
    mine = sorted(p.relative_to(out) for p in out.rglob("demo_*.hdf5"))
    one = sorted(p.relative_to(mw_tracks) for p in mw_tracks.rglob("demo_*.hdf5"))
    assert mine == one and len(one) == 2 and not list(out.rglob("*.partial"))

    def content(path):
        with h5py.File(path, "r") as f:
            data = {}
            f.visititems(lambda k, v: data.setdefault(k, v[()] if isinstance(v, h5py.Dataset) else None))
            return data, dict(f["root"].attrs)

    for rel in one:
        (a, attrs_a), (b, attrs_b) = content(out / rel), content(mw_tracks / rel)
        assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a if a[k] is not None)
        assert {k: str(v) for k, v in attrs_a.items()} == {k: str(v) for k, v in attrs_b.items()}
    # Rerun shard 1: its file is done, so nothing is tracked again.
    again = run_tracks(TracksConfig(data=str(mw_data), out_dir=str(out), tracker="sim", workers=1, shard="1/2"))
    assert (again["tracked"], again["skipped"], again["shard"]) == (0, 1, "1/2")
    for bad in ("2/2", "1", "a/b", "0/0"):
        with pytest.raises(ValueError, match="shard"):
            TracksConfig(shard=bad)
