"""Pieces that several benchmarks share, kept in one place so that they measure alike.

Not a benchmark itself. The benchmarks import it as ``from _common import ...``: running
``python benchmarks/<name>.py`` puts this folder first on ``sys.path`` (``scripts/device_check.py``
adds it too).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path


# ---------------------------------------------------------------------- timing
def timed(fn):
    """``(fn(), seconds it took)``."""
    t0 = time.perf_counter()
    result = fn()
    return result, time.perf_counter() - t0


def train_step_seconds(model, opt, batch: dict, steps: int) -> list[float]:
    """Seconds of each of ``steps`` training steps (forward, backward, optimiser step) on ``batch``.

    One more step runs first, untimed: it pays for the allocators' warm-up."""
    times = []
    for i in range(steps + 1):
        t0 = time.perf_counter()
        loss, _ = model(batch)
        loss.backward()
        opt.step()
        opt.zero_grad(set_to_none=True)
        if i:
            times.append(time.perf_counter() - t0)
    return times


def throughput(episodes: int, seconds: dict[str, float], unit: str) -> dict:
    """Two ways of running the same ``episodes``, slower first: each one's seconds and ``unit`` per
    minute, and the speed-up of the second over the first."""
    (slow, t_slow), (fast, t_fast) = seconds.items()
    return {
        f"{slow}_seconds": t_slow,
        f"{fast}_seconds": t_fast,
        f"{slow}_{unit}_per_min": 60 * episodes / t_slow,
        f"{fast}_{unit}_per_min": 60 * episodes / t_fast,
        "speedup": t_slow / t_fast,
    }


# ---------------------------------------------------------------------- `eval policy` on Meta-World
def add_metaworld_eval_arguments(parser, seeds: int) -> None:
    """The episodes an evaluation benchmark runs and its workers: ``--tasks``, ``--cameras``,
    ``--seeds``, ``--num-workers``."""
    from amplify_wm.sim.metaworld_env import AVDC_TASKS

    parser.add_argument("--tasks", nargs="+", default=list(AVDC_TASKS))
    parser.add_argument("--cameras", nargs="+", default=["corner", "corner2", "corner3"])
    parser.add_argument("--seeds", type=int, default=seeds)
    parser.add_argument("--num-workers", type=int, default=2)


def random_bundle(root: Path, world: tuple[Path, Path] | None = None) -> str:
    """A policy bundle under ``root`` of the experiments presets' AMPLIFY with seeded random weights
    (``bench_policy.build_stages``; ``world``: trained tokenizer and forward model dirs instead)."""
    from bench_policy import build_stages

    from policy.bundle import save_bundle

    dirs, _ = build_stages("experiments", root, use_codes=True, world=world)
    return str(save_bundle(root / "bundle", dirs["tokenizer"], dirs["forward"], dirs["inverse"]))


def cli_options(options: dict) -> list[str]:
    """``{"seeds": 3, "tasks": [...], "video": False}`` -> ``--seeds 3 --tasks '[...]' --video false``."""
    argv = []
    for key, value in options.items():
        if isinstance(value, bool):
            value = str(value).lower()
        elif isinstance(value, (list, tuple)):
            value = json.dumps(value)
        argv += [f"--{key}", str(value)]
    return argv


def run_eval_policy(checkout, prefix: list[str], a, policy: str, out: Path, **options) -> float:
    """``python PREFIX eval policy ...`` run in ``checkout``, its own code first on the path, on the
    episodes of ``a`` (``add_metaworld_eval_arguments``), with ``options`` and no progress bar, written
    to ``out``; the seconds it took."""
    options = {
        "policy": policy,
        "tasks": a.tasks,
        "cameras": a.cameras,
        "seeds": a.seeds,
        **options,
        "num_workers": a.num_workers,
        "progress": False,
        "out_dir": str(out),
    }
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, *prefix, "eval", "policy", *cli_options(options)],
        cwd=checkout,
        check=True,
        stdout=subprocess.DEVNULL,
        env={**os.environ, "PYTHONPATH": str(Path(checkout).resolve())},
    )
    return time.perf_counter() - t0


def task_episodes(out_dir: Path, tasks: list[str]) -> dict:
    """The episodes ``eval policy`` wrote to ``out_dir``, per task (success, success step, length)."""
    return {t: json.loads((out_dir / "tasks" / f"{t}.json").read_text())["episodes"] for t in tasks}
