"""LIBERO HDF5 and video-folder readers on tiny files written by the tests.

Shape legend: t - frames, H W - image size.
"""

from __future__ import annotations

import json
import os

import cv2
import h5py
import imageio.v3 as iio
import numpy as np
import pytest

from amplify_wm.data import keys
from amplify_wm.data import libero as libero_mod
from amplify_wm.data.libero import LiberoReader
from amplify_wm.data.reader import DataError, EpisodeRef
from amplify_wm.data.video import VideoFolderReader

T, HW = 5, 16
INSTRUCTION = "open the top drawer of the cabinet"


# ---------------------------------------------------------------------- LIBERO


def _stored_images(demo: int, view_offset: int) -> np.ndarray:  # (t H W 3) uint8
    """An asymmetric pattern: channel 0 encodes the row, channel 1 the column, channel 2 the
    frame, demo and view, so a flip or a mix-up shows."""
    rows, cols = np.meshgrid(np.arange(HW), np.arange(HW), indexing="ij")
    img = np.zeros((T, HW, HW, 3), np.uint8)
    img[..., 0] = rows * 10
    img[..., 1] = cols * 10
    img[..., 2] = (np.arange(T) + 10 * demo + view_offset)[:, None, None]
    return img


def _write_libero(path, demos=(10, 2), problem_info=True, image_size=HW, img_dtype=np.uint8):
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        if problem_info:
            info = {"problem_name": "libero_tabletop_manipulation", "language_instruction": INSTRUCTION}
            data.attrs["problem_info"] = json.dumps(info)
        for i in demos:
            demo = data.create_group(f"demo_{i}")
            obs = demo.create_group("obs")
            img = _stored_images(i, 0)
            if image_size != HW:
                img = np.zeros((T, image_size, image_size, 3), np.uint8)
            obs["agentview_rgb"] = img.astype(img_dtype)
            obs["eye_in_hand_rgb"] = _stored_images(i, 100)
            obs["joint_states"] = np.full((T, 7), i, np.float64)
            obs["gripper_states"] = np.full((T, 2), -i, np.float64)
            demo["actions"] = np.arange(T * 7, dtype=np.float64).reshape(T, 7) + i
    return path


@pytest.fixture
def libero_dir(tmp_path):
    folder = tmp_path / "libero_spatial"
    folder.mkdir()
    _write_libero(folder / "open_the_top_drawer_demo.hdf5")
    _write_libero(folder / "pick_up_the_bowl_demo.hdf5", demos=(0,), problem_info=False)
    return folder


def test_libero_refs_are_numeric_and_named(libero_dir):
    reader = LiberoReader(libero_dir)
    assert [(r.suite, r.task, r.index) for r in reader.refs()] == [
        ("libero_spatial", "open_the_top_drawer", 2),
        ("libero_spatial", "open_the_top_drawer", 10),
        ("libero_spatial", "pick_up_the_bowl", 0),
    ]
    assert len(reader) == 3
    assert reader.refs()[0].path == str(libero_dir / "open_the_top_drawer_demo.hdf5")
    reader.close()


def test_libero_tasks_select_files_and_a_missing_one_is_named(libero_dir):
    from amplify_wm.data.sources import open_reader

    reader = open_reader("libero", str(libero_dir), tasks=["pick_up_the_bowl"])
    assert {r.task for r in reader.refs()} == {"pick_up_the_bowl"} and len(reader.refs()) == 1
    with pytest.raises(
        DataError,
        match=r"no demo file for LIBERO task\(s\) \['open_the_fridge'\] .*found "
        r"\['open_the_top_drawer', 'pick_up_the_bowl'\]",
    ):
        LiberoReader(libero_dir, tasks=["pick_up_the_bowl", "open_the_fridge"])
    with pytest.raises(ValueError, match="selecting tasks is supported for source metaworld, libero and lerobot"):
        open_reader("video", str(libero_dir), tasks=["pick_up_the_bowl"])


def test_libero_episode_keys_shapes_and_flip(libero_dir):
    with LiberoReader(libero_dir) as reader:
        ep = reader.load(reader.refs()[1])  # demo_10
    assert set(ep) == {keys.IMAGES, keys.PROPRIO, keys.ACTIONS, keys.INSTRUCTION, keys.EPISODE_ID, keys.FPS}
    assert set(ep[keys.IMAGES]) == {"agentview", "eye_in_hand"}
    for view, offset in (("agentview", 0), ("eye_in_hand", 100)):
        img = ep[keys.IMAGES][view]
        assert img.shape == (T, HW, HW, 3) and img.dtype == np.uint8
        assert img.flags["C_CONTIGUOUS"]
        # Flipped vertically (the true view): output (r, c) is stored (H-1-r, c).
        np.testing.assert_array_equal(img, _stored_images(10, offset)[:, ::-1])
        assert tuple(img[3, 0, 0]) == ((HW - 1) * 10, 0, 3 + 100 + offset)
    with LiberoReader(libero_dir, orientation="rotate180") as reader:  # data preprocessed the old way
        rotated = reader.load(reader.refs()[1])[keys.IMAGES]["agentview"]
    np.testing.assert_array_equal(rotated, _stored_images(10, 0)[:, ::-1, ::-1])  # (H-1-r, W-1-c)
    assert ep[keys.PROPRIO].shape == (T, 9) and ep[keys.PROPRIO].dtype == np.float32
    np.testing.assert_array_equal(ep[keys.PROPRIO][0], [10] * 7 + [-10] * 2)
    assert ep[keys.ACTIONS].shape == (T, 7) and ep[keys.ACTIONS].dtype == np.float32
    assert ep[keys.ACTIONS][1, 0] == 7 + 10
    assert ep[keys.INSTRUCTION] == INSTRUCTION
    assert ep[keys.FPS] == 20.0
    assert ep[keys.EPISODE_ID] == EpisodeRef("libero_spatial", "open_the_top_drawer", 10)


def test_libero_no_flip_single_file_and_filename_instruction(libero_dir):
    path = libero_dir / "pick_up_the_bowl_demo.hdf5"
    reader = LiberoReader(path, views=("agentview",), suite="custom", orientation="none")
    (ref,) = reader.refs()
    assert (ref.suite, ref.task, ref.index) == ("custom", "pick_up_the_bowl", 0)
    ep = reader.load(ref)
    np.testing.assert_array_equal(ep[keys.IMAGES]["agentview"], _stored_images(0, 0))
    assert list(ep[keys.IMAGES]) == ["agentview"]
    assert ep[keys.INSTRUCTION] == "pick up the bowl"
    assert LiberoReader(path).suite == "libero_spatial"
    reader.close()


def test_libero_keeps_files_open_reopens_after_fork_and_closes(libero_dir, monkeypatch):
    reader = LiberoReader(libero_dir)
    refs = reader.refs()
    reader.load(refs[0])
    path = libero_dir / "open_the_top_drawer_demo.hdf5"
    handle = reader._handles[path]
    reader.load(refs[1])
    assert reader._handles[path] is handle  # kept open between loads
    # A forked child (another pid) must not reuse the parent's handle.
    parent_pid = os.getpid()
    monkeypatch.setattr(libero_mod.os, "getpid", lambda: parent_pid + 1)
    reader.load(refs[0])
    assert reader._handles[path] is not handle and handle.id.valid  # parent's handle untouched
    monkeypatch.undo()
    handle.close()
    reader.close()
    assert reader._handles == {}
    assert reader.load(refs[0])[keys.ACTIONS].shape == (T, 7)  # reopens after close
    reader.close()


def test_libero_truncated_and_garbage_files(tmp_path):
    path = _write_libero(tmp_path / "task_demo.hdf5")
    size = path.stat().st_size
    with open(path, "r+b") as f:
        f.truncate(size // 2)
    with pytest.raises(DataError, match="task_demo.hdf5"):
        LiberoReader(path).refs()
    garbage = tmp_path / "garbage_demo.hdf5"
    garbage.write_bytes(b"not an hdf5 file" * 100)
    with pytest.raises(DataError, match="garbage_demo.hdf5"):
        LiberoReader(garbage).refs()
    with pytest.raises(DataError, match="does not exist"):
        LiberoReader(tmp_path / "missing.hdf5")
    (tmp_path / "empty").mkdir()
    with pytest.raises(DataError, match="no .hdf5"):
        LiberoReader(tmp_path / "empty")


def test_libero_missing_key(tmp_path):
    path = _write_libero(tmp_path / "task_demo.hdf5")
    with h5py.File(path, "a") as f:
        del f["data/demo_10/obs/gripper_states"]
    reader = LiberoReader(path)
    reader.load(reader.refs()[0])  # demo_2 is intact
    with pytest.raises(DataError, match=r"task_demo\.hdf5.*'gripper_states'.*demo_10"):
        reader.load(reader.refs()[1])
    reader.close()


def test_libero_unknown_view(libero_dir):
    reader = LiberoReader(libero_dir, views=("agentview", "wrist"))
    with pytest.raises(DataError, match=r"'wrist'.*\['agentview', 'eye_in_hand'\]"):
        reader.load(reader.refs()[0])
    reader.close()


def test_libero_wrong_image_size_or_dtype(tmp_path):
    path = _write_libero(tmp_path / "big_demo.hdf5", image_size=24)
    reader = LiberoReader(path, image_size=(HW, HW))
    with pytest.raises(DataError, match=r"big_demo\.hdf5.*agentview_rgb.*\(24, 24\).*\(16, 16\)"):
        reader.load(reader.refs()[0])
    reader.close()
    path = _write_libero(tmp_path / "float_demo.hdf5", img_dtype=np.float32)
    reader = LiberoReader(path)
    with pytest.raises(DataError, match=r"agentview_rgb.*uint8.*float32"):
        reader.load(reader.refs()[0])
    reader.close()


# ---------------------------------------------------------------------- videos


def _frames(t=6, h=32, w=48) -> np.ndarray:  # (t H W 3) uint8 RGB
    """Left half pure red, right half a per-frame gray level, so channel order and frame
    order both show through lossy codecs."""
    frames = np.zeros((t, h, w, 3), np.uint8)
    frames[:, :, : w // 2] = (255, 0, 0)
    frames[:, :, w // 2 :] = (40 * np.arange(t))[:, None, None, None]
    return frames


def _write_mp4(path, frames, fps=10.0):
    path.parent.mkdir(parents=True, exist_ok=True)
    h, w = frames.shape[1:3]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    assert writer.isOpened()
    for f in frames:
        writer.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    writer.release()


@pytest.fixture
def video_root(tmp_path):
    root = tmp_path / "human_videos"
    _write_mp4(root / "open_drawer" / "clip_b.mp4", _frames())
    (root / "open_drawer" / "clip_b.txt").write_text("  open the drawer\nslowly \n")
    _write_mp4(root / "open_drawer" / "clip_a.mp4", _frames(t=4))
    gif_dir = root / "kitchen" / "pick-up_cup"
    gif_dir.mkdir(parents=True)
    iio.imwrite(gif_dir / "take1.gif", _frames(t=5), duration=100, loop=0)
    return root


def test_video_refs_tasks_and_instructions(video_root):
    reader = VideoFolderReader(video_root)
    assert [(r.suite, r.task, r.index, os.path.basename(r.path)) for r in reader.refs()] == [
        ("human_videos", "kitchen/pick-up_cup", 0, "take1.gif"),
        ("human_videos", "open_drawer", 0, "clip_a.mp4"),
        ("human_videos", "open_drawer", 1, "clip_b.mp4"),
    ]
    gif, clip_a, clip_b = (reader.load(r) for r in reader.refs())
    assert clip_b[keys.INSTRUCTION] == "open the drawer slowly"  # sidecar
    assert clip_a[keys.INSTRUCTION] == "open drawer"  # folder name
    assert gif[keys.INSTRUCTION] == "pick up cup"
    assert VideoFolderReader(video_root, suite="mine").refs()[0].suite == "mine"


def test_video_mp4_frames(video_root):
    reader = VideoFolderReader(video_root)
    ep = reader.load(reader.refs()[2])
    assert set(ep) == {keys.IMAGES, keys.INSTRUCTION, keys.EPISODE_ID, keys.FPS}
    frames = ep[keys.IMAGES]["video"]
    assert frames.shape == (6, 32, 48, 3) and frames.dtype == np.uint8
    assert ep[keys.FPS] == pytest.approx(10.0)
    red = frames[:, 8:24, 4:20].reshape(6, -1, 3).mean(axis=1)
    assert (red[:, 0] > 200).all() and (red[:, 2] < 50).all()  # RGB, not BGR
    gray = frames[:, 8:24, 28:44, 1].mean(axis=(1, 2))
    np.testing.assert_allclose(gray, 40 * np.arange(6), atol=8)


def test_video_gif_resize_and_max_frames(video_root):
    reader = VideoFolderReader(video_root, image_size=(16, 24), max_frames=3, view="cam")
    assert reader.views == ("cam",)
    for ref in reader.refs():
        ep = reader.load(ref)
        assert ep[keys.IMAGES]["cam"].shape == (3, 16, 24, 3)
    gif = VideoFolderReader(video_root).load(reader.refs()[0])
    assert gif[keys.IMAGES]["video"].shape == (5, 32, 48, 3)
    assert gif[keys.FPS] == pytest.approx(10.0)
    np.testing.assert_array_equal(gif[keys.IMAGES]["video"][:, 0, 0], [[255, 0, 0]] * 5)


def test_video_source_names_its_view_after_the_camera(video_root):
    from amplify_wm.data.sources import open_reader

    reader = open_reader("video", str(video_root), views=["agentview"])
    assert list(reader.load(reader.refs()[0])[keys.IMAGES]) == ["agentview"]
    assert list(open_reader("video", str(video_root)).load(reader.refs()[0])[keys.IMAGES]) == ["video"]
    with pytest.raises(ValueError, match="a video folder has one view"):
        open_reader("video", str(video_root), views=["agentview", "eye_in_hand"])


def test_video_errors(tmp_path):
    root = tmp_path / "vids"
    root.mkdir()
    with pytest.raises(DataError, match="no .mp4"):
        VideoFolderReader(root).refs()
    (root / "broken.mp4").write_bytes(b"\x00not a video" * 50)
    (root / "empty.gif").write_bytes(b"")
    reader = VideoFolderReader(root)
    for ref in reader.refs():
        with pytest.raises(DataError, match=os.path.basename(ref.path)):
            reader.load(ref)
    with pytest.raises(DataError, match="not a folder"):
        VideoFolderReader(root / "broken.mp4")


def test_gif_falls_back_to_imageio_when_cv2_fails(video_root, monkeypatch):
    from amplify_wm.data import video as video_mod

    monkeypatch.setattr(video_mod, "_read_cv2", lambda path, max_frames: ([], None))
    reader = VideoFolderReader(video_root, max_frames=4)
    gif = reader.load(reader.refs()[0])
    frames = gif[keys.IMAGES]["video"]
    assert frames.shape == (4, 32, 48, 3) and frames.dtype == np.uint8
    assert gif[keys.FPS] == pytest.approx(10.0)
    np.testing.assert_array_equal(frames[:, 0, 0], [[255, 0, 0]] * 4)
    with pytest.raises(DataError, match="clip_a.mp4"):  # no fallback for other containers
        reader.load(reader.refs()[1])


def test_video_folder_named_after_a_camera_tracks_and_loads_under_that_name(tmp_path):
    """`--views [agentview]` on `tracks` and `data.views [agentview]` in training: the track files and
    the loader agree on the name, so a forward model on these videos sees the robot's camera."""
    from amplify_wm.data.dataset import DataConfig, WindowDataset
    from amplify_wm.tracks.preprocess import TracksConfig, run_tracks

    root = tmp_path / "my_videos"
    rng = np.random.default_rng(0)
    for i in range(2):  # textured frames drifting right, so optical flow has something to follow
        base = rng.integers(0, 255, (32, 64, 3), dtype=np.uint8)
        _write_mp4(
            root / "open_drawer" / f"clip_{i}.mp4", np.stack([np.roll(base, t, axis=1)[:, :48] for t in range(20)])
        )
    run_tracks(
        TracksConfig(
            source="video",
            data=str(root),
            out_dir=str(tmp_path / "tracks"),
            tracker="opencv",
            views=["agentview"],
            image_size=(32, 48),
            grid_size=4,
            workers=0,
        )
    )
    cfg = DataConfig(
        source="video",
        data=str(root),
        tracks=str(tmp_path / "tracks"),
        views=["agentview"],
        image_size=(32, 48),
        val_fraction=0.0,
    )
    item = WindowDataset(cfg, fields=(keys.TRACKS, keys.IMAGES))[0]
    assert item[keys.TRACKS].shape[0] == 1 and tuple(item[keys.IMAGES].shape) == (1, 32, 48, 3)
    with pytest.raises(DataError, match=r"view.*video"):  # the default name does not find views made as agentview
        WindowDataset(DataConfig(**{**cfg.__dict__, "views": ["video"]}), fields=(keys.TRACKS,))[0]


def test_viz_tracks_draws_videos_tracked_at_another_size_on_frames_resized_as_the_tracker_did(tmp_path):
    """Own videos tracked with --image_size other than theirs: `viz tracks` resizes the frames as the
    tracker did instead of refusing the track files."""
    from amplify_wm.commands.viz_tracks import VizTracksConfig, visualize_tracks
    from amplify_wm.tracks.preprocess import TracksConfig, run_tracks

    root = tmp_path / "my_videos"
    base = np.random.default_rng(0).integers(0, 255, (48, 80, 3), dtype=np.uint8)
    _write_mp4(root / "open_drawer" / "clip_0.mp4", np.stack([np.roll(base, t, axis=1)[:, :64] for t in range(12)]))
    tracks = tmp_path / "tracks"
    tracked_at = {"image_size": (24, 32), "grid_size": 4, "workers": 0}  # half the videos' 48 x 64
    run_tracks(TracksConfig(source="video", data=str(root), out_dir=str(tracks), tracker="opencv", **tracked_at))
    out = visualize_tracks(
        VizTracksConfig(source="video", data=str(root), tracks=[str(tracks)], out=str(tmp_path / "t.gif"), scale=2)
    )
    frames = iio.imread(out)
    assert frames.shape[0] == 12 and frames.shape[1:3] == (48, 64)  # 24 x 32 frames at scale 2
