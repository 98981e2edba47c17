"""Hand-computed cases for ``amplify_wm.metrics.track_metrics``.

Shape legend: b - batch, t - time steps, n - points.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from amplify_wm.metrics import track_metrics


def _random_tracks(shape=(2, 4, 6, 2), seed=0) -> np.ndarray:  # (b t n 2)
    rng = np.random.default_rng(seed)
    return rng.uniform(-0.8, 0.8, size=shape).astype(np.float32)


def test_identical_tracks_are_perfect():
    gt = _random_tracks()
    m = track_metrics(gt.copy(), gt)
    assert m == {"mse": 0.0, "pixel_accuracy": 1.0, "delta_auc": 1.0}
    assert all(type(v) is float for v in m.values())


def test_row_offset_of_three_pixels():
    # 128 px image: 3 px along rows = 3 / 64 normalised; columns exact.
    gt = _random_tracks()
    pred = gt.astype(np.float64).copy()
    pred[..., 0] += 3 / 64
    m = track_metrics(pred, gt.astype(np.float64), image_size=(128, 128))
    # Half the coordinates (rows) have error 3 px, the other half (cols) 0 px.
    assert m["mse"] == pytest.approx((3 / 64) ** 2 / 2)
    assert m["pixel_accuracy"] == pytest.approx(0.5)
    # rows: 3 < tol for tol in 4..10 -> 7/10; cols: 1 for all tols -> (0.7 + 1.0) / 2
    assert m["delta_auc"] == pytest.approx(0.85)


def test_non_square_image_scales_each_axis():
    # H = 64 -> rows scale by 32; W = 256 -> cols scale by 128.
    # An offset of 0.1 normalised is 3.2 px along rows and 12.8 px along cols.
    gt = np.zeros((1, 3, 2), dtype=np.float64)
    pred = gt + 0.1
    m = track_metrics(pred, gt, image_size=(64, 256))
    assert m["pixel_accuracy"] == 0.0
    # rows: below tol for tol 4..10 -> 0.7; cols: never below 10 px -> 0.0
    assert m["delta_auc"] == pytest.approx(0.35)
    assert m["mse"] == pytest.approx(0.01)


def test_half_pixel_is_not_accurate():
    gt = np.zeros((1, 1, 2))
    assert track_metrics(gt + 0.49 / 64, gt)["pixel_accuracy"] == 1.0
    assert track_metrics(gt + 0.51 / 64, gt)["pixel_accuracy"] == 0.0


def test_numpy_and_torch_agree():
    gt = _random_tracks(seed=1)
    pred = gt + np.random.default_rng(2).normal(0, 0.05, gt.shape).astype(np.float32)
    m_np = track_metrics(pred, gt)
    m_torch = track_metrics(torch.from_numpy(pred), torch.from_numpy(gt))
    assert m_np == pytest.approx(m_torch, rel=1e-12)
    assert 0.0 < m_np["pixel_accuracy"] < m_np["delta_auc"] < 1.0


def test_valid_mask_restricts_the_average():
    gt = np.zeros((1, 2, 2, 2))
    pred = gt.copy()
    pred[0, 1, 1] = 0.5  # a big error on one point (32 px on both axes)
    valid = np.ones((1, 2, 2), dtype=bool)
    full = track_metrics(pred, gt)
    assert full["pixel_accuracy"] == pytest.approx(6 / 8)
    valid[0, 1, 1] = False
    masked = track_metrics(pred, gt, valid=valid)
    assert masked == {"mse": 0.0, "pixel_accuracy": 1.0, "delta_auc": 1.0}
    masked_torch = track_metrics(pred, gt, valid=torch.from_numpy(valid))
    assert masked_torch == masked


def test_include_first_drops_the_trivial_step():
    gt = np.zeros((1, 2, 1, 2))
    pred = gt.copy()
    pred[0, 1] = 1.0  # wrong at t = 1 only
    assert track_metrics(pred, gt)["pixel_accuracy"] == 0.5
    assert track_metrics(pred, gt, include_first=False)["pixel_accuracy"] == 0.0


def test_shape_mismatch_raises():
    with pytest.raises(ValueError, match=r"same shape.*\(2, 4, 6, 2\).*\(2, 4, 5, 2\)"):
        track_metrics(np.zeros((2, 4, 6, 2)), np.zeros((2, 4, 5, 2)))
    with pytest.raises(ValueError, match="last dim|\\(\\.\\.\\., t, n, 2\\)"):
        track_metrics(np.zeros((4, 6, 3)), np.zeros((4, 6, 3)))
    with pytest.raises(ValueError, match="valid must have shape"):
        track_metrics(np.zeros((4, 6, 2)), np.zeros((4, 6, 2)), valid=np.ones((4, 5), bool))


def test_nan_and_empty_mask_raise():
    gt = np.zeros((3, 2, 2))
    pred = gt.copy()
    pred[1, 0, 0] = np.nan
    with pytest.raises(ValueError, match="pred holds 1 NaN"):
        track_metrics(pred, gt)
    with pytest.raises(ValueError, match="gt holds 1 NaN"):
        track_metrics(gt, pred)
    with pytest.raises(ValueError, match="masks out every point"):
        track_metrics(gt, gt, valid=np.zeros((3, 2), bool))


def test_track_scores_equal_the_metrics_over_the_whole_split_whatever_the_batching():
    import torch

    from amplify_wm.metrics import TrackScores, moving_points

    g = torch.Generator().manual_seed(0)
    true = (torch.rand(10, 1, 1, 6, 2, generator=g) * 1.6 - 0.8).repeat(1, 1, 5, 1, 1)
    true[:, :, 1:, :3] += torch.rand(10, 1, 4, 3, 2, generator=g) * 0.2  # half the points move
    pred = true + torch.randn(true.shape, generator=g) * 0.02
    tasks = ["a"] * 4 + ["b"] * 6
    whole = {"all": track_metrics(pred, true), "moving": track_metrics(pred, true, valid=moving_points(true))}
    for sizes in ([10], [3, 3, 4], [1] * 10):
        scores, start = TrackScores(), 0
        for n in sizes:
            scores.add(true[start : start + n], {"p": pred[start : start + n]}, tasks[start : start + n])
            start += n
        r = scores.result()
        assert r["windows"] == 10
        for k, v in whole["all"].items():
            assert r["p"][k] == pytest.approx(v, rel=1e-9), (sizes, k)
        for k, v in whole["moving"].items():
            assert r["moving_points"]["p"][k] == pytest.approx(v, rel=1e-9), (sizes, k)
        b = r["per_task"]["b"]
        assert b["windows"] == 6 and b["p"]["mse"] == pytest.approx(track_metrics(pred[4:], true[4:])["mse"])


def test_moving_points_numpy_equals_torch():
    import torch

    from amplify_wm.metrics import moving_points

    rng = np.random.default_rng(0)
    gt = np.repeat(rng.uniform(-1, 1, (2, 1, 5, 2)), 4, axis=1)  # (b t n 2), every point static
    gt[0, 2:, 1, 0] += 3 / 64  # 1.5 px at 128 px: moving
    gt[1, 3, 4, 1] += 1 / 64  # 0.5 px: below the 1 px threshold
    mask = moving_points(gt)
    assert isinstance(mask, np.ndarray) and mask.shape == (2, 4, 5)
    assert mask[0, :, 1].all() and mask.sum() == 4  # the whole track of the one moving point
    assert np.array_equal(mask, moving_points(torch.from_numpy(gt)).numpy())
    with pytest.raises(TypeError, match="numpy array or a torch tensor"):
        moving_points(gt.tolist())


def test_track_scores_per_episode_recompose_the_split_and_pair_two_predictions():
    import torch

    from amplify_wm.metrics import TrackScores, moving_points

    g = torch.Generator().manual_seed(1)
    true = (torch.rand(12, 1, 1, 6, 2, generator=g) * 1.6 - 0.8).repeat(1, 1, 5, 1, 1)
    true[:, :, 1:, :3] += torch.rand(12, 1, 4, 3, 2, generator=g) * 0.2  # half the points move
    good = true + torch.randn(true.shape, generator=g) * 0.01
    bad = true + torch.randn(true.shape, generator=g) * 0.05
    tasks = ["a"] * 6 + ["b"] * 6
    episodes = [0, 0, 1, 1, 2, 2, 3, 3, 3, 4, 4, 4]  # windows of one episode may share a batch or not
    scores = TrackScores()
    for start, n in ((0, 5), (5, 4), (9, 3)):
        sl = slice(start, start + n)
        scores.add(true[sl], {"good": good[sl], "bad": bad[sl]}, tasks[sl], episodes[sl])
    eps = scores.per_episode()
    assert [e["episode"] for e in eps] == [0, 1, 2, 3, 4] and [e["task"] for e in eps] == ["a"] * 3 + ["b"] * 2
    mv = moving_points(true)
    assert sum(e["moving_steps"] for e in eps) == int(mv.sum())
    whole = scores.result()["moving_points"]
    for name in ("good", "bad"):  # the episodes' weighted means are the split's
        recomposed = sum(e[name]["delta_auc"] * e["moving_steps"] for e in eps) / int(mv.sum())
        assert recomposed == pytest.approx(whole[name]["delta_auc"], rel=1e-9)
    ep3 = [6, 7, 8]
    assert eps[3]["good"]["mse"] == pytest.approx(track_metrics(good[ep3], true[ep3], valid=mv[ep3])["mse"])
    paired = scores.paired("good", "bad")
    assert paired["difference"] == pytest.approx(whole["good"]["delta_auc"] - whole["bad"]["delta_auc"])
    assert paired["ahead"] == 5 and paired["interval"][0] > 0 and paired["units"] == 5
    with pytest.raises(ValueError, match="episodes given for"):
        scores.add(true[:2], {"good": good[:2]}, tasks[:2], [0])
    with pytest.raises(ValueError, match="pass episodes"):
        TrackScores().paired("good", "bad")
