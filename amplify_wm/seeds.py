"""How results state their uncertainty: over rollouts, over held-out episodes, and over training seeds.

- **Over rollouts** (one policy's successes): ``wilson_interval``, the binomial (Wilson score)
  interval of a success rate; ``pooled_stderr`` treats every rollout as one draw of one rate, and
  ``stratified_stderr`` is the standard error of the mean of per-task rates, which is smaller when
  successes cluster in a few tasks. Tables say which one they print.
- **Over training seeds**: a model's number from one training run carries that run's training
  noise, which on these small runs can dwarf the evaluation's standard error. ``over_seeds`` gives
  the mean and the spread (sample s.d., ddof = 1); ``bootstrap_interval`` a percentile interval of the
  mean; ``permutation_test`` the exact two-sided p of a difference between two sets of seeds, with
  its floor: the smallest p the seed counts can reach (0.10 for 3 seeds against 3, 0.33 for 2 against
  2), so a claim that cannot reach significance says so. ``exceeds_spread`` (mean difference > its
  s.d.) is a rule of thumb, not a test.
- **Over held-out episodes** (two models scored on the same episodes of one run): ``paired_bootstrap``,
  the weighted mean difference and a bootstrap interval that resamples whole episodes. It is the
  evaluation's noise for one trained model; the spread over training seeds comes on top of it.
"""

from __future__ import annotations

import itertools
import math
import random
from collections.abc import Sequence


def over_seeds(values: Sequence[float]) -> dict:
    """One number per training seed -> its mean, sample s.d. (None for one seed), min, max and n."""
    vals = [float(v) for v in values]
    if not vals:
        raise ValueError("over_seeds needs at least one value")
    if any(math.isnan(v) for v in vals):
        raise ValueError(f"a per-seed value is NaN: {vals}")
    n = len(vals)
    mean = sum(vals) / n
    sd = math.sqrt(sum((v - mean) ** 2 for v in vals) / (n - 1)) if n > 1 else None
    return {"mean": mean, "sd": sd, "min": min(vals), "max": max(vals), "n": n, "values": vals}


def paired_over_seeds(a: Sequence[float], b: Sequence[float]) -> dict:
    """Per seed ``a[s] - b[s]`` (the two conditions of seed s), summarised by ``over_seeds``."""
    if len(a) != len(b):
        raise ValueError(f"paired over seeds needs one value of each condition per seed, got {len(a)} and {len(b)}")
    return over_seeds([x - y for x, y in zip(a, b)])


def exceeds_spread(diff: dict, target: float = 0.0) -> bool:
    """True when a difference summarised over seeds reaches ``target`` and its mean exceeds its spread.

    One seed has no spread, so it never counts as shown.
    """
    return diff["sd"] is not None and diff["mean"] >= target and diff["mean"] > diff["sd"]


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """The Wilson score interval (95 % by default) of a success rate from ``successes`` of ``n``."""
    if n < 1 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n and n >= 1, got {successes} of {n}")
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def pooled_stderr(successes: int, n: int) -> float:
    """The binomial standard error of all ``n`` rollouts taken as draws of one success rate."""
    p = successes / n
    return math.sqrt(p * (1 - p) / n)


def stratified_stderr(per_task: Sequence[tuple[int, int]]) -> float:
    """The standard error of the mean of per-task success rates, ``per_task`` = [(successes, n), ...]:
    each task's binomial variance, averaged over the tasks."""
    k = len(per_task)
    return math.sqrt(sum((s / n) * (1 - s / n) / n for s, n in per_task)) / k


def permutation_test(a: Sequence[float], b: Sequence[float]) -> dict:
    """Exact two-sided permutation test of mean(a) - mean(b) over every split of the pooled values
    into groups of len(a) and len(b): ``p`` (the share of splits whose |difference| reaches the
    observed one), ``floor`` (the smallest p these group sizes allow) and the difference."""
    a, b = [float(x) for x in a], [float(x) for x in b]
    if not a or not b:
        raise ValueError("a permutation test needs values in both groups")
    pooled, n = a + b, len(a)
    observed = abs(sum(a) / n - sum(b) / len(b))
    splits = list(itertools.combinations(range(len(pooled)), n))
    total = sum(pooled)

    def diff(idx):
        sa = sum(pooled[i] for i in idx)
        return abs(sa / n - (total - sa) / len(b))

    diffs = [diff(idx) for idx in splits]
    hits = sum(d >= observed - 1e-12 for d in diffs)
    most = max(diffs)
    floor = sum(d >= most - 1e-12 for d in diffs) / len(splits)
    return {"p": hits / len(splits), "floor": floor, "difference": sum(a) / n - sum(b) / len(b), "splits": len(splits)}


def bootstrap_interval(values: Sequence[float], level: float = 0.95, draws: int = 10000, seed: int = 0) -> tuple:
    """A percentile bootstrap interval of the mean of ``values`` (seeded, so it is reproducible)."""
    vals = [float(v) for v in values]
    if len(vals) < 2:
        raise ValueError("a bootstrap interval needs at least two values")
    rng = random.Random(seed)
    return _percentiles(sorted(sum(rng.choices(vals, k=len(vals))) / len(vals) for _ in range(draws)), level)


def _percentiles(means: list[float], level: float) -> tuple[float, float]:
    """The percentile interval at ``level`` of sorted bootstrap draws."""
    n = len(means)
    return means[int((1 - level) / 2 * n)], means[min(n - 1, int((1 + level) / 2 * n))]


def paired_bootstrap(
    a: Sequence[float],
    b: Sequence[float],
    weights: Sequence[float] | None = None,
    level: float = 0.95,
    draws: int = 10000,
    seed: int = 0,
) -> dict:
    """Two conditions scored on the same units (held-out episodes): their weighted mean difference
    ``a - b`` and a percentile bootstrap interval of it, resampling whole units (so the points or
    windows of one episode stay together), seeded. ``weights``: what each unit's score averages
    over (its moving point-steps), so the difference equals the one over the whole split; equal when
    None. Also how many units ``a`` is ahead on, behind on, and the units counted."""
    x, y = [float(v) for v in a], [float(v) for v in b]
    w = [1.0] * len(x) if weights is None else [float(v) for v in weights]
    if not len(x) == len(y) == len(w):
        raise ValueError(f"paired scores need one value of each condition per unit, got {len(x)}, {len(y)}, {len(w)}")
    if len(x) < 2:
        raise ValueError("a paired bootstrap needs at least two units")
    if not all(math.isfinite(v) for v in x + y + w) or any(v < 0 for v in w) or sum(w) <= 0:
        raise ValueError("paired scores and weights must be finite, the weights non-negative and not all 0")
    d = [p - q for p, q in zip(x, y)]

    def mean_diff(idx) -> float:
        total = sum(w[i] for i in idx)
        return sum(w[i] * d[i] for i in idx) / total if total > 0 else 0.0

    rng = random.Random(seed)
    units = range(len(d))
    means = sorted(mean_diff(rng.choices(units, k=len(d))) for _ in range(draws))
    return {
        "difference": mean_diff(units),
        "interval": list(_percentiles(means, level)),
        "level": level,
        "ahead": sum(v > 0 for v in d),
        "behind": sum(v < 0 for v in d),
        "units": len(d),
        "draws": draws,
    }
