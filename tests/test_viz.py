"""Track drawing and video writing (``amplify_wm.tracks.viz``).

Shape legend: t - frames, h - horizon, n - points.
"""

from __future__ import annotations

import cv2
import imageio.v3 as iio
import numpy as np
import pytest

from amplify_wm.tracks.grid import normalise
from amplify_wm.tracks.viz import draw_tracks, render_track_frames, render_track_video, write_video

SIZE = (32, 32)
RED = (255, 0, 0)
YELLOW = (255, 255, 0)


def _moving_and_static() -> np.ndarray:  # (h=5 n=2 2)
    """Point 0 moves right along row 8 from col 4 to col 28 (pixel centres); point 1 stays at
    pixel (24, 16)."""
    cols = np.linspace(4.5, 28.5, 5)
    moving = np.stack([np.full(5, 8.5), cols], axis=-1)
    static = np.tile([24.5, 16.5], (5, 1))
    return normalise(np.stack([moving, static], axis=1), SIZE)


def test_output_shape_and_dtype():
    frame = np.zeros((*SIZE, 3), np.uint8)
    out = draw_tracks(frame, _moving_and_static(), scale=3)
    assert out.shape == (96, 96, 3) and out.dtype == np.uint8
    assert draw_tracks(frame, _moving_and_static()).shape == (32, 32, 3)
    assert frame.max() == 0  # the input frame is not drawn on


def test_moving_track_is_red_with_yellow_start():
    frame = np.zeros((*SIZE, 3), np.uint8)
    out = draw_tracks(frame, _moving_and_static())
    assert tuple(out[8, 4]) == YELLOW  # current point
    assert tuple(out[8, 8]) == RED  # first segment, fully opaque
    # Every pixel along the path (past the dot) is red-ish, fading towards the end.
    path = out[8, 7:29]
    assert (path[:, 0] > 60).all() and (path[:, 1:] == 0).all()
    assert out[8, 27, 0] < out[8, 8, 0]
    # Off the path nothing is drawn.
    assert out[2:6].max() == 0 and out[12:20].max() == 0


def test_track_follows_image_size_and_scale():
    # Tracks normalised for a 32x32 image, drawn on a 64x64 frame upscaled x2: 4x the pixels.
    frame = np.zeros((64, 64, 3), np.uint8)
    out = draw_tracks(frame, _moving_and_static(), image_size=SIZE, scale=2)
    assert out.shape == (128, 128, 3)
    assert tuple(out[8 * 4 + 2, 4 * 4 + 2]) == YELLOW
    assert tuple(out[8 * 4 + 2, 8 * 4 + 2]) == RED


def test_hide_static_hides_the_static_point():
    frame = np.zeros((*SIZE, 3), np.uint8)
    shown = draw_tracks(frame, _moving_and_static(), hide_static=False)
    hidden = draw_tracks(frame, _moving_and_static(), hide_static=True)
    assert tuple(shown[24, 16]) == YELLOW
    assert hidden[20:29, 12:21].max() == 0
    assert tuple(hidden[8, 4]) == YELLOW  # the moving point is kept


def test_occluded_points_are_dimmer():
    frame = np.zeros((*SIZE, 3), np.uint8)
    vis = np.ones((5, 2), bool)
    vis[:, 1] = False
    out = draw_tracks(frame, _moving_and_static(), vis=vis)
    assert 0 < out[24, 16, 0] < 255 and out[24, 16, 2] == 0
    assert tuple(out[8, 4]) == YELLOW


def test_bad_inputs_raise():
    frame = np.zeros((*SIZE, 3), np.uint8)
    with pytest.raises(ValueError, match=r"tracks must have shape \( h n 2\)|tracks must have"):
        draw_tracks(frame, np.zeros((5, 2, 3), np.float32))
    with pytest.raises(ValueError, match="frame must be"):
        draw_tracks(frame.astype(np.float32), _moving_and_static())
    bad = _moving_and_static()
    bad[2, 0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        draw_tracks(frame, bad)
    with pytest.raises(ValueError, match="vis must be bool"):
        draw_tracks(frame, _moving_and_static(), vis=np.ones((5, 3), bool))


def _clip(t=4):
    """t frames of distinct brightness, tracks (t 5 2 2) re-seeded at every frame."""
    images = np.stack([np.full((*SIZE, 3), 30 * i, np.uint8) for i in range(t)])
    tracks = np.repeat(_moving_and_static()[None], t, axis=0)
    return images, tracks


def test_gif_is_written_and_readable(tmp_path):
    images, tracks = _clip()
    path = render_track_video(images, tracks, tmp_path / "sub" / "tracks.gif", fps=10)
    frames = iio.imread(path, index=None)
    assert frames.shape[:3] == (4, 96, 96)
    assert iio.immeta(path)["duration"] == 100
    assert sorted(p.name for p in path.parent.iterdir()) == ["tracks.gif"]  # no temp file left


def test_mp4_side_by_side(tmp_path):
    images, tracks = _clip(t=3)
    shifted = tracks.copy()
    shifted[..., 0] += 0.25
    path = render_track_video(
        images, None, tmp_path / "cmp.mp4", side_by_side={"sim": tracks, "opencv": shifted}, scale=2
    )
    cap = cv2.VideoCapture(str(path))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 3
    assert int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)) == 64 * 2 + 4
    cap.release()
    frames = render_track_frames(images, None, side_by_side={"sim": tracks, "opencv": (shifted, None)}, scale=2)
    assert frames.shape == (3, 64, 132, 3)
    # The second panel shows the shifted tracks: its static point is 4 px (x2) lower.
    left, right = frames[0, :, :64], frames[0, :, 68:]
    assert tuple(left[49, 33]) == YELLOW and tuple(right[49 + 8, 33]) == YELLOW
    assert tuple(right[49, 33]) != YELLOW
    assert (left[2:12, 2:40] == 255).all(axis=-1).any()  # a white label


def test_video_errors_leave_no_file(tmp_path):
    images, tracks = _clip()
    with pytest.raises(ValueError, match="unsupported video suffix"):
        render_track_video(images, tracks, tmp_path / "x.avi")
    with pytest.raises(ValueError, match="cover 3 frames, images have 4"):
        render_track_video(images, tracks[:3], tmp_path / "x.gif")
    assert list(tmp_path.iterdir()) == []


def test_webm_is_vp8_and_reads_back(tmp_path, capfd):
    """.webm is VP8 (browsers play it, unlike OpenCV's mp4v), frames and rate read back, and FFmpeg's
    tag notice does not reach the terminal."""
    frames = np.zeros((6, 32, 48, 3), np.uint8)
    frames[..., 0] = (40 * np.arange(6))[:, None, None]
    path = write_video(frames, tmp_path / "clip.webm", fps=5.0)
    assert "not supported" not in capfd.readouterr().err
    cap = cv2.VideoCapture(str(path))
    codec = int(cap.get(cv2.CAP_PROP_FOURCC)).to_bytes(4, "little").decode()
    read = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        read.append(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB))
    assert codec.upper() == "VP80" and cap.get(cv2.CAP_PROP_FPS) == 5.0 and len(read) == 6
    assert np.abs(np.stack(read)[..., 0].astype(int).mean((1, 2)) - 40 * np.arange(6)).max() < 8  # lossy, in order
