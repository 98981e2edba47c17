"""Track-prediction metrics of the AMPLIFY paper (Table 1: MSE, pixel accuracy, Δ_AUC).

Shape legend: b - any leading batch dims, t - time steps (t = 0 included), n - points.

Tracks are normalised (row, col) in [-1, 1] (see ``tracks.grid``). Every metric is averaged per
*coordinate*, as in the reference implementation: the row error and the column error of a point
count as two separate samples.

- ``mse``:            mean squared error in normalised units.
- ``pixel_accuracy``: share of coordinates whose error is below half a pixel.
- ``delta_auc``:      mean over tolerances 1, 2, …, 10 px of the share of coordinates whose error
                      is below the tolerance (TAP-Vid style δ_avg with a finer, linear ladder).

Errors are converted to pixels per axis: rows scale by H/2, columns by W/2.
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np

from amplify_wm.seeds import paired_bootstrap

PIXEL_ACCURACY_THRESHOLD_PX = 0.5
DELTA_AUC_TOLERANCES_PX = tuple(float(tol) for tol in range(1, 11))


def _to_numpy(name: str, x: Any) -> np.ndarray:
    """A numpy array or a torch tensor (any device, any float dtype) -> float64 numpy array."""
    torch = sys.modules.get("torch")  # a tensor can only exist if torch is already imported
    if torch is not None and isinstance(x, torch.Tensor):
        return x.detach().to("cpu", torch.float64).numpy()
    if isinstance(x, np.ndarray):
        return x.astype(np.float64, copy=False)
    raise TypeError(f"{name} must be a numpy array or a torch tensor, got {type(x).__name__}")


def track_metrics(
    pred: Any,  # (b... t n 2) normalised (row, col), numpy or torch
    gt: Any,  # (b... t n 2) normalised (row, col), numpy or torch
    image_size: tuple[int, int] = (128, 128),
    valid: Any | None = None,  # (b... t n) bool, True where a point counts; default all
    include_first: bool = True,
) -> dict[str, float]:
    """MSE, pixel accuracy and Δ_AUC of predicted tracks against ground truth.

    ``include_first=True`` reproduces the reference numbers, which average over t = 0 too (there
    prediction and ground truth share the query grid, so it is trivially correct); pass False to
    leave that first step out. Returns python floats under ``mse``, ``pixel_accuracy``,
    ``delta_auc``.
    """
    # 1. Check inputs.
    pred_np = _to_numpy("pred", pred)
    gt_np = _to_numpy("gt", gt)
    if pred_np.shape != gt_np.shape:
        raise ValueError(f"pred and gt must have the same shape, got pred {pred_np.shape} and gt {gt_np.shape}")
    if pred_np.ndim < 3 or pred_np.shape[-1] != 2:
        raise ValueError(f"pred and gt must have shape (..., t, n, 2) (row, col), got {pred_np.shape}")
    if len(image_size) != 2 or min(image_size) <= 0:
        raise ValueError(f"image_size must be (H, W) with positive sizes, got {image_size}")
    for name, arr in (("pred", pred_np), ("gt", gt_np)):
        if not np.isfinite(arr).all():
            bad = int((~np.isfinite(arr)).sum())
            raise ValueError(f"{name} holds {bad} NaN/inf values (shape {arr.shape})")

    if valid is None:
        valid_np = np.ones(pred_np.shape[:-1], dtype=bool)
    else:
        valid_np = _valid_to_numpy(valid)
        if valid_np.shape != pred_np.shape[:-1]:
            raise ValueError(
                f"valid must have shape {pred_np.shape[:-1]} (pred without its last dim), got {valid_np.shape}"
            )
    if not include_first:
        if pred_np.shape[-3] < 2:
            raise ValueError(f"include_first=False needs at least 2 time steps, got t={pred_np.shape[-3]}")
        pred_np, gt_np = pred_np[..., 1:, :, :], gt_np[..., 1:, :, :]
        valid_np = valid_np[..., 1:, :]
    if not valid_np.any():
        raise ValueError("valid masks out every point: no coordinate left to average over")

    # 2. Per-coordinate errors, in normalised units and in pixels (rows * H/2, cols * W/2).
    err = pred_np - gt_np  # (b... t n 2)
    half_size = np.asarray(image_size, dtype=np.float64) / 2
    err_px = np.abs(err) * half_size  # (b... t n 2)
    coord_valid = np.broadcast_to(valid_np[..., None], err.shape)  # both coords of a valid point
    sq_err = (err**2)[coord_valid]
    err_px = err_px[coord_valid]

    # 3. Averages.
    pixel_accuracy = float(np.mean(err_px < PIXEL_ACCURACY_THRESHOLD_PX))
    delta_auc = float(np.mean([np.mean(err_px < tol) for tol in DELTA_AUC_TOLERANCES_PX]))
    return {"mse": float(np.mean(sq_err)), "pixel_accuracy": pixel_accuracy, "delta_auc": delta_auc}


def _valid_to_numpy(valid: Any) -> np.ndarray:
    torch = sys.modules.get("torch")
    if torch is not None and isinstance(valid, torch.Tensor):
        valid = valid.detach().cpu().numpy()
    if not isinstance(valid, np.ndarray) or valid.dtype != np.bool_:
        raise TypeError(
            f"valid must be a bool numpy array or torch tensor, got {type(valid).__name__} "
            f"of dtype {getattr(valid, 'dtype', None)}"
        )
    return valid


def moving_points(gt: Any, image_size: tuple[int, int] = (128, 128), threshold_px: float = 1.0) -> Any:
    """(b... t n) bool mask of the points whose true track leaves its start by more than
    ``threshold_px`` at some step (torch in, torch out; numpy in, numpy out). Scores restricted to
    these points show what zero motion cannot get right; ~90 % of a Meta-World grid is static
    background."""
    if isinstance(gt, np.ndarray):
        g = gt.astype(np.float64, copy=False)
        if g.ndim < 3 or g.shape[-1] != 2:
            raise ValueError(f"gt must have shape (..., t, n, 2) (row, col), got {g.shape}")
        disp = np.abs((g - g[..., :1, :, :]) * (np.asarray(image_size, np.float64) / 2)).max(axis=-1)
        return np.broadcast_to(disp.max(axis=-2, keepdims=True) > threshold_px, disp.shape).copy()
    torch = sys.modules.get("torch")
    if torch is None or not isinstance(gt, torch.Tensor):
        raise TypeError(f"gt must be a numpy array or a torch tensor, got {type(gt).__name__}")
    half = torch.tensor(image_size, dtype=torch.float32, device=gt.device) / 2
    disp = ((gt - gt[..., :1, :, :]) * half).abs().amax(dim=-1)  # (b... t n) pixels
    moving = disp.amax(dim=-2, keepdim=True) > threshold_px  # (b... 1 n)
    return moving.expand_as(disp)


class TrackScores:
    """Running means of ``track_metrics`` for several predictions of the same true tracks.

    Over all points and over the moving points (``moving_points``), for all windows and per
    task; each mean is weighted by what it averages over (windows, or moving point-steps), so the
    result equals the metric over the whole split, whatever the batching. Given each window's
    episode, the moving points are also scored per episode (``per_episode``), and ``paired``
    compares two predictions episode by episode (``amplify_wm.seeds.paired_bootstrap``).
    """

    ALL = "all tasks"

    def __init__(self, image_size: tuple[int, int] = (128, 128)):
        self.image_size = tuple(image_size)
        self.sums: dict[tuple[str, str, str], dict[str, float]] = {}  # (scope, task, name) -> metric sums
        self.weights: dict[tuple[str, str, str], float] = {}
        self.windows: dict[str, int] = {}
        self.point_steps: dict[str, int] = {}
        self.moving_steps: dict[str, int] = {}
        self.episodes: dict[int, dict] = {}  # episode -> {task, moving_steps, sums: {name: metric sums}}

    def add(self, true: Any, preds: dict[str, Any], tasks: list[str], episodes: list[int] | None = None) -> None:
        """true (b v t n 2) and each prediction (b v t n 2) normalised (row, col); ``tasks`` one per
        window, and ``episodes`` (optional) the held-out episode each window comes from."""
        torch = sys.modules["torch"]
        moving = moving_points(true, self.image_size)
        if episodes is not None:
            if len(episodes) != len(tasks):
                raise ValueError(f"{len(episodes)} episodes given for {len(tasks)} windows")
            self._add_episodes(true, preds, moving, tasks, episodes)
        groups = {self.ALL: list(range(len(tasks)))}
        for i, task in enumerate(tasks):
            groups.setdefault(task, []).append(i)
        for task, idx in groups.items():
            sel = torch.as_tensor(idx, device=true.device)
            t, mv = true[sel], moving[sel]
            m = int(mv.sum())
            self.windows[task] = self.windows.get(task, 0) + len(idx)
            self.point_steps[task] = self.point_steps.get(task, 0) + mv.numel()
            self.moving_steps[task] = self.moving_steps.get(task, 0) + m
            for name, pred in preds.items():
                p = pred[sel]
                self._add(("all", task, name), track_metrics(p, t, self.image_size), len(idx))
                if m:
                    self._add(("moving", task, name), track_metrics(p, t, self.image_size, valid=mv), m)

    def _add_episodes(self, true, preds: dict[str, Any], moving, tasks: list[str], episodes: list[int]) -> None:
        torch = sys.modules["torch"]
        rows: dict[int, list[int]] = {}
        for i, ep in enumerate(episodes):
            rows.setdefault(int(ep), []).append(i)
        for ep, idx in rows.items():
            sel = torch.as_tensor(idx, device=true.device)
            mv = moving[sel]
            m = int(mv.sum())
            rec = self.episodes.setdefault(ep, {"task": tasks[idx[0]], "moving_steps": 0, "sums": {}})
            if rec["task"] != tasks[idx[0]]:
                raise ValueError(f"episode {ep} was given tasks {rec['task']!r} and {tasks[idx[0]]!r}")
            rec["moving_steps"] += m
            if not m:
                continue
            for name, pred in preds.items():
                sums = rec["sums"].setdefault(name, {})
                for k, v in track_metrics(pred[sel], true[sel], self.image_size, valid=mv).items():
                    sums[k] = sums.get(k, 0.0) + v * m

    def per_episode(self) -> list[dict]:
        """Per episode with moving points: its task, moving point-steps and each prediction's
        moving-point metrics (their weighted mean over the episodes is the split's)."""
        return [
            {
                "episode": ep,
                "task": rec["task"],
                "moving_steps": rec["moving_steps"],
                **{name: {k: v / rec["moving_steps"] for k, v in sums.items()} for name, sums in rec["sums"].items()},
            }
            for ep, rec in sorted(self.episodes.items())
            if rec["moving_steps"]
        ]

    def paired(self, a: str, b: str, metric: str = "delta_auc", **kwargs) -> dict:
        """Prediction ``a`` against ``b`` on the moving points, episode by episode: ``a - b`` of the
        split's means of ``metric`` and a bootstrap interval over episodes (``paired_bootstrap``)."""
        eps = self.per_episode()
        if not eps:
            raise ValueError("paired needs per-episode scores: pass episodes to add()")
        out = paired_bootstrap(
            [e[a][metric] for e in eps], [e[b][metric] for e in eps], [e["moving_steps"] for e in eps], **kwargs
        )
        return {"metric": metric, "a": a, "b": b, **out}

    def _add(self, key: tuple[str, str, str], metrics: dict[str, float], weight: float) -> None:
        sums = self.sums.setdefault(key, {})
        for k, v in metrics.items():
            sums[k] = sums.get(k, 0.0) + v * weight
        self.weights[key] = self.weights.get(key, 0.0) + weight

    def _means(self, scope: str, task: str) -> dict[str, dict[str, float]]:
        return {
            name: {k: v / self.weights[(s, t, name)] for k, v in sums.items()}
            for (s, t, name), sums in self.sums.items()
            if s == scope and t == task
        }

    def result(self) -> dict:
        """``{name: metrics}`` over all points, ``moving_points`` {share, name: metrics}, and ``per_task``."""
        if not self.windows:
            raise ValueError("no windows were scored")

        def block(task: str) -> dict:
            return {
                **self._means("all", task),
                "moving_points": {
                    "share": self.moving_steps[task] / self.point_steps[task],
                    **self._means("moving", task),
                },
            }

        tasks = sorted(t for t in self.windows if t != self.ALL)
        return {
            "windows": self.windows[self.ALL],
            **block(self.ALL),
            "per_task": {t: {"windows": self.windows[t], **block(t)} for t in tasks},
        }
