"""Learning curves as a PNG next to the run, from its ``train_log.jsonl``.

One panel with the training and validation loss over optimizer steps, then one panel per
validation metric (accuracy, MSE, ΔAUC, ...). The trainer redraws the file after every
evaluation and at the end, so a stopped run keeps a picture of how far it got.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from amplify_wm.config import atomic_path

SKIP = {"step", "split", "lr", "samples", "grad_norm", "time_s", "cpu_s"}  # bookkeeping, not learning curves
MAX_PANELS = 8


def _save_png(fig, out: str | Path) -> None:
    """Write ``fig`` to ``out`` as PNG, atomically, and free it."""
    import matplotlib.pyplot as plt

    with atomic_path(Path(out)) as tmp:
        fig.savefig(tmp, format="png", dpi=90)
    plt.close(fig)


def read_log(path: str | Path) -> dict[str, dict[str, list[tuple[int, float]]]]:
    """split -> metric -> [(step, value)] from a ``train_log.jsonl``."""
    out: dict[str, dict[str, list[tuple[int, float]]]] = {}
    for line in Path(path).read_text().splitlines():
        if not line.strip():
            continue
        rec = json.loads(line)
        for k, v in rec.items():
            if k in SKIP or not isinstance(v, (int, float)) or not math.isfinite(v):
                continue
            out.setdefault(rec["split"], {}).setdefault(k, []).append((int(rec["step"]), float(v)))
    return out


def plot_learning_curves(log_path: str | Path, out: str | Path, title: str | None = None) -> Path:
    """Write the curves of ``log_path`` to ``out`` (PNG, atomically); returns ``out``."""
    import matplotlib

    matplotlib.use("Agg")  # files only, never a window
    import matplotlib.pyplot as plt

    log = read_log(log_path)
    train, val = log.get("train", {}), log.get("val", {})
    metrics = [k for k in val if k != "loss"][: MAX_PANELS - 1]
    panels = 1 + len(metrics)
    cols = min(panels, 4)
    rows = math.ceil(panels / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 3 * rows), squeeze=False)
    ax = axes[0][0]
    for split, series, style in (("train", train.get("loss"), "-"), ("val", val.get("loss"), "o-")):
        if series:
            steps, values = zip(*series)
            ax.plot(steps, values, style, label=f"{split} loss", markersize=3)
    ax.set_xlabel("step")
    ax.set_title("loss")
    if any(v > 0 for _, v in train.get("loss", []) + val.get("loss", [])):
        ax.set_yscale("log")
    ax.legend()
    for i, name in enumerate(metrics, start=1):
        ax = axes[i // cols][i % cols]
        steps, values = zip(*val[name])
        ax.plot(steps, values, "o-", markersize=3, color="tab:orange", label="val")
        if name in train:
            t_steps, t_values = zip(*train[name])
            ax.plot(t_steps, t_values, "-", alpha=0.6, color="tab:blue", label="train")
        ax.set_title(f"{name}")
        ax.set_xlabel("step")
        ax.legend()
    for j in range(panels, rows * cols):
        axes[j // cols][j % cols].axis("off")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    _save_png(fig, out)
    return Path(out)


def compare_runs(
    logs: dict[str, str | Path],
    out: str | Path,
    metrics: list[str],
    x: str = "cpu_s",
    title: str | None = None,
    references: dict[str, dict[str, float]] | None = None,
) -> dict[str, dict[str, list[tuple[float, float]]]]:
    """Validation ``metrics`` of several runs against their training time (``x``: ``cpu_s`` or
    ``time_s``, logged by the trainer, evaluation excluded), one panel per metric, to ``out`` (PNG).
    ``references``: metric -> {label: value}, drawn as dashed horizontal lines (e.g. zero motion).

    Returns name -> metric -> [(time, value)], the points drawn. Runs whose logs have no ``x``
    (written before the trainer logged time) are refused, not drawn against steps.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    points: dict[str, dict[str, list[tuple[float, float]]]] = {}
    for name, path in logs.items():
        recs = [json.loads(ln) for ln in Path(path).read_text().splitlines() if ln.strip()]
        val = [r for r in recs if r.get("split") == "val"]
        if not val or any(x not in r for r in val):
            raise ValueError(f"{path}: validation records without {x!r} (a log from before time was logged?)")
        points[name] = {m: [(float(r[x]), float(r[m])) for r in val if m in r] for m in metrics}
    fig, axes = plt.subplots(1, len(metrics), figsize=(4.5 * len(metrics), 3.4), squeeze=False)
    for ax, m in zip(axes[0], metrics):
        for name, series in points.items():
            if series[m]:
                xs, ys = zip(*series[m])
                ax.plot([v / 60 for v in xs], ys, "o-", markersize=3, label=name)
        for label, value in (references or {}).get(m, {}).items():
            ax.axhline(value, color="black", linestyle="--", linewidth=1, label=label)
        ax.set_xlabel(f"training {'CPU' if x == 'cpu_s' else 'wall'} minutes")
        ax.set_title(m)
        ax.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    _save_png(fig, out)
    return points
