"""Local-window displacement classes: hand-computed classes, round trip, clamping, bad input.

Shape legend: b - batch, v - views, t - time steps, n - points.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from amplify_wm.tracks import classes_to_displacement, classes_to_points, displacement_classes, logits_to_points

CENTRE = 7 * 15 + 7  # zero motion in the default 15 x 15 window


def _to_norm(pixels, image_size=(128, 128)) -> np.ndarray:  # (... 2) (row, col) pixels
    return (np.asarray(pixels, dtype=np.float64) * 2 / np.array(image_size) - 1).astype(np.float32)


def _two_frames(start_px, end_px, image_size=(128, 128)) -> np.ndarray:  # (t=2 n=1 2)
    return _to_norm([[start_px], [end_px]], image_size)


def _integer_tracks(shape=(2, 3, 6, 5), image_size=(128, 128), max_step=7, seed=0) -> np.ndarray:
    """Random tracks on integer pixels, steps |d| <= max_step.  Returns (shape... 2) normalised."""
    rng = np.random.default_rng(seed)
    *lead, t, n = shape
    start = rng.integers(30, 90, size=(*lead, 1, n, 2))
    steps = rng.integers(-max_step, max_step + 1, size=(*lead, t - 1, n, 2))
    pixels = np.concatenate([start, start + np.cumsum(steps, axis=-3)], axis=-3)
    return _to_norm(pixels, image_size)


@pytest.mark.parametrize("kind", ["numpy", "torch"])
@pytest.mark.parametrize("shape", [(6, 5), (3, 6, 5), (2, 3, 6, 5)])
def test_round_trip_on_integer_pixels(kind, shape):
    x = _integer_tracks(shape)
    if kind == "torch":
        x = torch.from_numpy(x)
    classes = displacement_classes(x)
    assert type(classes) is type(x)
    assert tuple(classes.shape) == shape[:-2] + (shape[-2] - 1, shape[-1])
    assert classes.dtype in (np.int64, torch.int64)
    decoded = classes_to_points(classes, x[..., 0, :, :])
    assert type(decoded) is type(x) and tuple(decoded.shape) == tuple(x.shape)
    assert decoded.dtype in (np.float32, torch.float32)
    np.testing.assert_allclose(np.asarray(decoded), np.asarray(x), atol=1e-5, rtol=0)
    # Frame 0 is the start, exactly.
    np.testing.assert_array_equal(np.asarray(decoded[..., 0, :, :]), np.asarray(x[..., 0, :, :]))


def test_numpy_and_torch_agree():
    rng = np.random.default_rng(3)
    x = rng.uniform(-0.9, 0.9, size=(2, 8, 7, 2)).astype(np.float32)
    np.testing.assert_array_equal(displacement_classes(x), displacement_classes(torch.from_numpy(x)).numpy())


def test_zero_motion_is_the_centre_class():
    x = _integer_tracks((1, 9)).repeat(4, axis=0)  # (t=4 n=9 2)
    classes = displacement_classes(x)
    assert classes.shape == (3, 9)
    assert (classes == CENTRE).all()
    assert CENTRE == 112


def test_known_displacement():
    x = _two_frames([40, 50], [42, 47])  # dr = +2, dc = -3
    assert displacement_classes(x).item() == (2 + 7) * 15 + (-3 + 7) == 139
    d = classes_to_displacement(np.array([[139]]))
    np.testing.assert_allclose(d[0, 0], [2 * 2 / 128, -3 * 2 / 128], atol=1e-7)


def test_large_jumps_are_clamped_to_the_window_edge():
    assert displacement_classes(_two_frames([40, 50], [60, 50])).item() == (7 + 7) * 15 + 7  # dr=+20 -> +7
    assert displacement_classes(_two_frames([40, 50], [40, 20])).item() == 7 * 15 + 0  # dc=-30 -> -7
    assert displacement_classes(_two_frames([40, 50], [0, 127])).item() == 0 * 15 + 14


def test_both_frames_are_rounded():
    # Row 10.4 -> 11.6 px: round(11.6) - round(10.4) = 12 - 10 = +2 (not round(1.2) = 1).
    assert displacement_classes(_two_frames([10.4, 50.0], [11.6, 50.0])).item() == (2 + 7) * 15 + 7
    # Column 20.6 -> 21.4 px: 21 - 21 = 0 although the point moved 0.8 px.
    assert displacement_classes(_two_frames([30.0, 20.6], [30.0, 21.4])).item() == CENTRE


def test_non_square_image_scales_each_axis():
    image_size = (64, 128)  # (H, W)
    x = _two_frames([20, 20], [23, 18], image_size)  # dr = +3, dc = -2 pixels
    assert displacement_classes(x, image_size=image_size).item() == (3 + 7) * 15 + (-2 + 7)
    # The same normalised motion on a square 128 image is twice as many row pixels.
    assert displacement_classes(x).item() == (6 + 7) * 15 + (-2 + 7)
    d = classes_to_displacement(np.array([[(3 + 7) * 15 + 5]]), image_size=image_size)
    np.testing.assert_allclose(d[0, 0], [3 * 2 / 64, -2 * 2 / 128], atol=1e-7)
    decoded = classes_to_points(displacement_classes(x, image_size=image_size), x[0], image_size=image_size)
    np.testing.assert_allclose(decoded, x, atol=1e-5)


def test_other_window():
    x = _two_frames([40, 50], [42, 40])  # dr = +2, dc = -10 -> clamped to -2 in a 5 x 5 window
    assert displacement_classes(x, window=5).item() == (2 + 2) * 5 + 0
    d = classes_to_displacement(np.array([[20]]), window=5)
    np.testing.assert_allclose(d[0, 0], [2 * 2 / 128, -2 * 2 / 128], atol=1e-7)


def test_torch_keeps_device_and_accepts_numpy_start():
    x = torch.from_numpy(_integer_tracks((4, 3)))
    classes = displacement_classes(x)
    decoded = classes_to_points(classes, x[0].numpy())
    assert isinstance(decoded, torch.Tensor) and decoded.device == classes.device
    torch.testing.assert_close(decoded, x, atol=1e-5, rtol=0)


@pytest.mark.parametrize("window", [14, 1, 0, -3, 2])
def test_bad_window_raises(window):
    x = _integer_tracks((3, 2))
    with pytest.raises(ValueError, match="window"):
        displacement_classes(x, window=window)
    with pytest.raises(ValueError, match="window"):
        classes_to_displacement(np.zeros((2, 2), dtype=np.int64), window=window)


@pytest.mark.parametrize("shape", [(5, 2), (3, 4, 3), (1, 4, 2)])
def test_bad_points_shape_raises(shape):
    with pytest.raises(ValueError, match=r"\(" + ", ".join(map(str, shape)) + r"\)"):
        displacement_classes(np.zeros(shape, dtype=np.float32))


@pytest.mark.parametrize("bad", [-1, 225])
def test_out_of_range_class_raises(bad):
    classes = np.full((2, 3), CENTRE, dtype=np.int64)
    classes[1, 2] = bad
    with pytest.raises(ValueError, match="225"):
        classes_to_displacement(classes)
    with pytest.raises(ValueError, match="225"):
        classes_to_points(torch.from_numpy(classes), torch.zeros(3, 2))


def test_float_classes_and_mismatched_start_raise():
    with pytest.raises(ValueError, match="integer"):
        classes_to_displacement(np.zeros((2, 3), dtype=np.float32))
    with pytest.raises(ValueError, match="start"):
        classes_to_points(np.zeros((2, 3), dtype=np.int64), np.zeros((4, 2), dtype=np.float32))


# ---------------------------------------------------------------------- decoding from logits
def _logits(classes: torch.Tensor, confident: float = 50.0) -> torch.Tensor:  # (b... t-1 n) -> (b... t-1 n c)
    return torch.nn.functional.one_hot(classes, 225).float() * confident


def test_every_decoding_of_certain_logits_is_the_classes_own():
    classes = torch.from_numpy(displacement_classes(_integer_tracks()))
    start = torch.from_numpy(_integer_tracks()[..., 0, :, :])
    want = classes_to_points(classes, start)
    for decode in ("argmax", "expected", "expected_moving"):
        assert torch.allclose(logits_to_points(_logits(classes), start, decode=decode), want, atol=1e-6), decode


def test_expected_displacement_is_the_mean_of_two_equal_classes_and_static_points_stay():
    # One point-step split evenly between +2 and +4 rows (argmax: one of them); one point whose
    # argmax is zero motion with a quarter of its mass 4 px to the right.
    logits = torch.full((1, 2, 225), -30.0)  # (t-1=1 n=2 c)
    logits[0, 0, (7 + 2) * 15 + 7] = logits[0, 0, (7 + 4) * 15 + 7] = 0.0
    logits[0, 1, CENTRE], logits[0, 1, 7 * 15 + 11] = 0.0, float(np.log(1 / 3))
    start = torch.zeros(2, 2)
    px = 2 / 128  # one pixel, normalised
    expected = logits_to_points(logits, start, decode="expected")
    assert torch.allclose(expected[1, 0], torch.tensor([3 * px, 0.0]), atol=1e-6)
    assert torch.allclose(expected[1, 1], torch.tensor([0.0, px]), atol=1e-6)  # static drifts 1/4 * 4 px
    moving = logits_to_points(logits, start, decode="expected_moving")
    assert torch.allclose(moving[1, 0], torch.tensor([3 * px, 0.0]), atol=1e-6)
    assert torch.equal(moving[1, 1], start[1])  # argmax says it stays
    argmax = logits_to_points(logits, start)
    assert argmax[1, 0, 0] in (2 * px, 4 * px)


def test_decoding_refuses_an_unknown_mode_and_a_wrong_class_count():
    with pytest.raises(ValueError, match="decode must be one of"):
        logits_to_points(torch.zeros(1, 2, 225), torch.zeros(2, 2), decode="mean")
    with pytest.raises(ValueError, match=r"\(..., T-1, N, 225\)"):
        logits_to_points(torch.zeros(1, 2, 224), torch.zeros(2, 2))
