"""The experiment's plot: mean success per condition and method, the scripted expert as a line."""

from __future__ import annotations

import statistics
from pathlib import Path

from amplify_wm.config import atomic_path
from policy.experiments.table import group_runs


def _number(x: str) -> float | None:
    try:
        return float(x)
    except ValueError:
        return None


def plot_results(results: dict, path: Path) -> Path:
    """Mean success (+- standard error) per condition and method; the expert as a line. Conditions
    that are all numbers (demos, tasks) make a curve per method on a log axis, others grouped bars.
    Several runs of one method and condition (training seeds) make one point or bar at their
    mean, each run a dot, the error bar their spread (standard deviation)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = results["runs"]
    groups = group_runs(rows)
    xs = list(dict.fromkeys(str(r.get("x", "")) for r in rows))
    curve = len(xs) > 1 and all(_number(x) is not None for x in xs)
    methods = list(dict.fromkeys(r["method"] for r in rows))
    width = 0.8 / max(1, len(methods))  # no run recorded yet (`--only '["expert"]'` first): the expert's line alone
    fig, ax = plt.subplots(figsize=(max(4.0, 1.2 * len(xs) * max(1, len(methods)) / 2 + 2), 3.6))
    for m, method in enumerate(methods):
        pos, mean, err = [], [], []
        for i, x in enumerate(xs):
            same = groups.get((method, x))
            if not same:
                continue
            rates = [100 * r["mean_success"] for r in same]
            pos.append(_number(x) if curve else i - 0.4 + width * (m + 0.5))
            mean.append(statistics.mean(rates))
            if len(same) == 1:
                err.append(100 * same[0]["mean_stderr"])
            else:
                err.append(statistics.stdev(rates))
                ax.plot([pos[-1]] * len(rates), rates, "k.", ms=4, zorder=3)
        if curve:
            ax.errorbar(pos, mean, yerr=err, capsize=3, marker="o", label=method)
        else:
            ax.bar(pos, mean, width * 0.95, yerr=err, capsize=3, label=method)
    if results.get("expert"):
        ax.axhline(100 * results["expert"]["mean_success"], color="0.3", ls="--", lw=1, label="scripted expert")
    if curve:
        values = sorted(_number(x) for x in xs)
        if values[0] > 0 and values[-1] / values[0] >= 8:
            ax.set_xscale("log")
        ax.set_xticks(values, [f"{v:g}" for v in values])
        ax.minorticks_off()
    else:
        ax.set_xticks(range(len(xs)), xs)
    ax.set_xlabel(results["x_label"])
    ax.set_ylabel("mean success (%)")
    ax.set_ylim(0, 105)
    ax.set_title(results["name"])
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)
    return path
