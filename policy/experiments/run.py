"""Running an experiment: train what is missing, bundle, evaluate; skip what is complete.

A stage folder is complete when its ``stage.json`` holds its key; an incomplete one is resumed by
the stage itself (``train.resume``). A run is complete when ``<out_dir>/runs/<name>.json``
(written atomically after its evaluation) holds the run's key; a complete run is skipped without
loading any model.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import time
from pathlib import Path

from amplify_wm.commands.forward import train_forward
from amplify_wm.config import atomic_write_text, save_config, to_dict
from amplify_wm.data.libero import LIBERO_FPS
from amplify_wm.training.runs import stable_hash, train_once
from policy.bundle import save_bundle
from policy.evaluate import EvalPolicyConfig, evaluate_policy
from policy.experiments.config import EXPERIMENT_VERSION, EXPERT, ExperimentConfig
from policy.experiments.plan import RunPlan, eval_task_keys, plan_experiment
from policy.experiments.plot import plot_results
from policy.experiments.table import results_table
from policy.train import train_inverse

log = logging.getLogger(__name__)


def _bundle(cfg: ExperimentConfig, run: RunPlan, trained: dict[str, Path]) -> Path:
    out = Path(cfg.stages_dir) / "bundles" / run.bundle_key
    if (out / "bundle.json").is_file():
        return out
    forward = None
    if run.forward is not None:
        forward = trained[run.forward.key] if run.forward.train is not None else run.forward.model_dir
    tokenizer = run.inverse.tokenizer if run.inverse.model.use_codes else None
    if run.inverse.data.source == "libero":  # one frame per control step, at LIBERO's 20 Hz
        stride, hz = 1, {"sim_hz": LIBERO_FPS}
    else:
        stride, hz = _frame_stride(run.inverse.data.data), {}
    return save_bundle(out, tokenizer, forward, Path(run.inverse.out_dir) / "model", frame_stride=stride, **hz)


def _frame_stride(data_dir: str) -> int:
    """The data's frame_stride (recorded in every Meta-World task file), so the bundle acts at its rate."""
    from amplify_wm.data.hdf5 import open_h5

    for path in sorted(Path(data_dir).glob("*.hdf5"))[:1]:
        with open_h5(path) as f:
            if "data" in f and "frame_stride" in f["data"].attrs:
                return int(f["data"].attrs["frame_stride"])
    return 4  # no stride recorded: Meta-World's, every 4th simulator step (configs/data/)


def _record_path(cfg: ExperimentConfig, name: str) -> Path:
    return Path(cfg.out_dir) / "runs" / f"{name}.json"


def _read_record(cfg: ExperimentConfig, name: str, key: str) -> dict | None:
    path = _record_path(cfg, name)
    if not path.is_file():
        return None
    try:
        rec = json.loads(path.read_text())
    except json.JSONDecodeError:
        return None
    if rec.get("key") != key or not Path(rec.get("eval_results", "")).is_file():
        return None
    return rec


def _summary(result: dict) -> dict:
    tasks = {t: {k: r[k] for k in ("success_rate", "stderr", "episodes")} for t, r in result["tasks"].items()}
    return {
        "tasks": tasks,
        "mean_success": result["mean_success"],
        "mean_stderr": result["mean_stderr"],
        "episodes": result["episodes"],
        "per_camera": result.get("per_camera", {}),
    }


def _evaluate(cfg: ExperimentConfig, ev: EvalPolicyConfig, name: str, policy: str, key: str, extra: dict) -> dict:
    """One row: reused when complete, else evaluated and recorded atomically."""
    rec = _read_record(cfg, name, key)
    if rec is not None:
        log.info("%s: complete (%s), skipped", name, _record_path(cfg, name))
        return {**rec, "reused": True}
    t0 = time.perf_counter()
    out = Path(cfg.out_dir) / "eval" / name
    result = evaluate_policy(dataclasses.replace(ev, policy=policy, out_dir=str(out)))
    rec = {
        "key": key,
        "name": name,
        **extra,
        "policy": policy,
        "eval_results": str(out / "results.json"),
        "eval_seconds": time.perf_counter() - t0,
        **_summary(result),
    }
    atomic_write_text(_record_path(cfg, name), json.dumps(rec, indent=2))
    return {**rec, "reused": False}


def _expert_row(cfg: ExperimentConfig, ev, eval_key: str) -> dict | None:
    """The scripted expert's row: evaluated on the experiment's seeds, or its recorded one (None without it)."""
    expert_key = stable_hash({"version": EXPERIMENT_VERSION, "expert": eval_key})
    if cfg.expert and cfg.selected(EXPERT):
        return _evaluate(cfg, ev, EXPERT, EXPERT, expert_key, {"method": "scripted expert", "x": "", "kind": "expert"})
    if cfg.expert and (rec := _read_record(cfg, EXPERT, expert_key)) is not None:
        return {**rec, "reused": True}
    return None


def run_experiment(cfg: ExperimentConfig) -> dict:
    t0 = time.perf_counter()
    # 1. Everything resolved and checked before anything trains.
    runs, ev, eval_key = plan_experiment(cfg)
    out = Path(cfg.out_dir)
    save_config(cfg, out / "experiment_config.yaml")
    # 2. Per run: train what is missing, bundle, evaluate (each step skipped when complete).
    trained: dict[str, Path] = {}
    rows = []
    for run in runs:
        extra = {
            "method": run.spec.method,
            "x": run.spec.x,
            "kind": run.kind,
            "train_tasks": run.inverse.data.tasks,
            "inverse": run.inverse.out_dir,
            "forward": str(run.forward.model_dir) if run.forward else None,
        }
        rec = _read_record(cfg, run.spec.name, run.key)
        if rec is not None:
            log.info("%s: complete (%s), skipped", run.spec.name, _record_path(cfg, run.spec.name))
            rows.append({**rec, "reused": True})
            continue
        if not cfg.selected(run.spec.name, run.spec.method):
            log.info("%s: not in only %s and not recorded yet: left out of this table", run.spec.name, cfg.only)
            continue
        f = run.forward
        if f is not None and f.train is not None and f.key not in trained:
            trained[f.key] = train_once("forward", f.train, f.key, train_forward)[0]
        train_once("inverse", run.inverse, run.inverse_key, train_inverse)
        bundle = _bundle(cfg, run, trained)
        rows.append(_evaluate(cfg, ev, run.spec.name, str(bundle), run.key, {**extra, "bundle": str(bundle)}))
    # 3. The scripted expert on the same seeds.
    expert = _expert_row(cfg, ev, eval_key)
    # 4. The table, its JSON and the plot.
    results = {
        "version": EXPERIMENT_VERSION,
        "name": cfg.name,
        "description": cfg.description,
        "x_label": cfg.x_label,
        "tasks": eval_task_keys(ev),
        "split": to_dict(cfg.split) if cfg.split else None,
        "eval": {k: v for k, v in to_dict(ev).items() if k not in ("policy", "out_dir")},
        "runs": rows,
        "expert": expert,
        "seconds": time.perf_counter() - t0,
    }
    atomic_write_text(out / "results.json", json.dumps(results, indent=2))
    atomic_write_text(out / "results.md", results_table(results))
    plot_results(results, out / "results.png")
    return {
        "out_dir": str(out),
        "results": str(out / "results.json"),
        "runs": {
            r["name"]: {"mean_success": r["mean_success"], "mean_stderr": r["mean_stderr"], "reused": r["reused"]}
            for r in rows + ([expert] if expert else [])
        },
    }
