"""Results over training seeds: the mean, the spread, and whether a difference exceeds it.

A model's number from one training run carries that run's training noise, which on these small
runs can dwarf the evaluation's standard error (docs/RESULTS.md, the policy experiments repeated
over training seeds). So a comparison repeated over
training seeds is summarised by the mean over seeds and their spread (the sample standard
deviation, ddof = 1), and a difference counts as shown only when its mean exceeds that spread.
"""

from __future__ import annotations

import math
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
