"""Pieces the stage commands share: one training run, a model's fingerprint, a stage trained once
(skipped when complete, resumed when interrupted, retrained when its config changed), the device
choice and the held-out tracks GIF.

Shape legend: t - frames (one window per frame), v - views, h - track horizon, n - points.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch

from amplify_wm.pretrained import fingerprint

log = logging.getLogger(__name__)

STAGE_JSON = "stage.json"  # a stage folder's marker: {"key", "kind", "complete", "fingerprint", "config"}
# Fields that change where or how visibly a stage runs, not what it learns: left out of its key.
BOOKKEEPING = (
    "out_dir",
    "cache_dir",
    "tokenizer",
    "forward",
    "train.resume",
    "train.progress",
    "train.tracker",
    "train.num_workers",
)
# Fields that change nothing at these values (a stage trains as it did without them): left out of its
# key at that value, so the stages trained before such a field existed keep their keys.
NEUTRAL_VALUES = {"train.time_limit_s": None}


def train_stage(model, train_set, val_set, cfg, model_extra: dict) -> dict:
    """Train ``model`` with the one trainer into ``cfg.out_dir`` (its config saved beside the run);
    ``model_extra`` is recorded in the saved model (its data / text configs). Returns the summary."""
    from amplify_wm.config import save_config, to_dict
    from amplify_wm.training.trainer import Trainer

    out = Path(cfg.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    save_config(cfg, out / "config.yaml")
    model_extra = {**model_extra, **frame_orientation(train_set)}
    trainer = Trainer(model, train_set, val_set, cfg.train, out, run_config=to_dict(cfg), model_extra=model_extra)
    result = trainer.fit()
    n_params = sum(p.numel() for p in model.parameters())
    return {"out_dir": str(out), "model": str(out / "model"), "parameters": n_params, **result}


def frame_orientation(dataset) -> dict[str, str]:
    """``{"frame_orientation": o}`` for LIBERO data (else empty), recorded in the saved model: how its
    upside-down frames were turned upright in training (``DataConfig.orientation``, ``auto`` resolved
    from the track files), so that evaluation turns the simulator's frames the same way."""
    windows = getattr(dataset, "windows", dataset)  # the stages' datasets wrap a WindowDataset
    cfg = getattr(windows, "cfg", None)
    if cfg is not None and getattr(cfg, "source", None) == "libero":
        return {"frame_orientation": str(windows.orientation)}
    return {}


def dotted(tree: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested mappings -> dotted keys (``{"data": {"tasks": x}}`` -> ``{"data.tasks": x}``)."""
    out = {}
    for key, value in tree.items():
        if isinstance(value, dict) and value:
            out.update(dotted(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def stable_hash(what: Any) -> str:
    """16 hex digits of sha256 over ``what`` as sorted JSON: the key of a stage or a result."""
    return hashlib.sha256(json.dumps(what, sort_keys=True, default=str).encode()).hexdigest()[:16]


def stable_config(cfg: Any, leave_out: tuple[str, ...] = BOOKKEEPING) -> dict[str, Any]:
    """A config's dotted values without the bookkeeping fields (and everything under them) and without
    the fields at their neutral value (``NEUTRAL_VALUES``)."""
    from amplify_wm.config import to_dict

    return {
        k: v
        for k, v in dotted(to_dict(cfg)).items()
        if not any(k == f or k.startswith(f + ".") for f in leave_out)
        and not (k in NEUTRAL_VALUES and v == NEUTRAL_VALUES[k])
    }


def _read_marker(out: Path) -> dict | None:
    try:
        return json.loads((out / STAGE_JSON).read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None


def stage_complete(out: str | Path, key: str) -> bool:
    """Whether ``out`` holds a finished training of the stage keyed ``key``."""
    out = Path(out)
    marker = _read_marker(out)
    return (
        marker is not None
        and marker.get("key") == key
        and marker.get("complete", True)
        and (out / "model" / "config.json").is_file()
    )


def train_once(kind: str, train_cfg, key: str, train_fn: Callable) -> tuple[Path, bool]:
    """Train one stage into ``train_cfg.out_dir`` unless it is complete for ``key``: (model dir, trained?).

    1. Complete with this key: skipped.
    2. A folder marked with another key (its config or an upstream model changed): moved aside to
       ``<out_dir>.previous`` (replacing an older one), then trained from scratch.
    3. Otherwise (interrupted, or new): marked with the key, trained, resuming from the newest
       checkpoint when there is one; marked complete with the model's fingerprint at the end.
    """
    from amplify_wm.config import atomic_write_text, to_dict

    out = Path(train_cfg.out_dir)
    if stage_complete(out, key):
        log.info("%s %s: complete, not retrained", kind, out)
        return out / "model", False
    marker = _read_marker(out)
    if marker is not None and marker.get("key") != key:
        previous = out.with_name(out.name + ".previous")
        shutil.rmtree(previous, ignore_errors=True)
        out.rename(previous)
        log.warning(
            "%s %s: its config or inputs changed; the old run is moved to %s, training anew", kind, out, previous
        )
    resume = out.exists()  # an interrupted training continues from its newest checkpoint (the trainer finds it)
    log.info("%s %s: %s", kind, out, "resuming" if resume else "training")
    record = {"key": key, "kind": kind, "config": to_dict(train_cfg)}
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / STAGE_JSON, json.dumps({**record, "complete": False}, indent=2))
    train_fn(dataclasses.replace(train_cfg, train=dataclasses.replace(train_cfg.train, resume=resume)))
    atomic_write_text(
        out / STAGE_JSON, json.dumps({**record, "complete": True, "fingerprint": fingerprint(out / "model")}, indent=2)
    )
    return out / "model", True


def _train_job(job) -> str:
    """One stage in its own process, on one thread (``train_side_by_side``'s worker)."""
    kind, train_cfg, key, train_fn = job
    torch.set_num_threads(1)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    return str(train_once(kind, train_cfg, key, train_fn)[0])


def train_side_by_side(jobs: list[tuple[str, Any, str, Callable]], parallel: bool = True) -> list[str]:
    """Train every ``(kind, config, key, train_fn)`` job with ``train_once``; their model dirs.

    ``parallel``: each job in its own process at once, one thread each. Whether that beats one after
    the other on every thread depends on how a model's step scales over threads: on 2 cores the main
    job's two video models and its forward model and regressor gain, its inverse models do not
    (``benchmarks/bench_side_by_side.py``; docs/RESULTS.md, "The main job on a fresh clone").
    ``train_fn`` must be a module-level function (the processes are spawned; their loader workers
    are forked, ``trainer._worker_context``). Each job skips or resumes on its own key."""
    if not parallel or len(jobs) < 2:
        return [str(train_once(*job)[0]) for job in jobs]
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(len(jobs), mp_context=multiprocessing.get_context("spawn")) as pool:
        return list(pool.map(_train_job, jobs))


def resolve_device(choice: str) -> torch.device:
    """``auto`` = the GPU when there is one; else the device named."""
    if choice == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(choice)
