"""How results state their uncertainty: over rollouts, and over training seeds.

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
    means = sorted(sum(rng.choices(vals, k=len(vals))) / len(vals) for _ in range(draws))
    lo = means[int((1 - level) / 2 * draws)]
    hi = means[min(draws - 1, int((1 + level) / 2 * draws))]
    return lo, hi
