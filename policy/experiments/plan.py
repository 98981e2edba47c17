"""Planning an experiment: every stage config resolved and checked, and keyed, before anything trains.

A stage's key hashes everything its result depends on (the resolved config, minus bookkeeping such
as ``out_dir`` and ``train.num_workers``, and the fingerprints of the frozen models it reads); a
run's key adds the evaluation's. ``plan_experiment`` is step 1 of ``run_experiment``.
"""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path
from typing import Any

from amplify_wm.commands.forward import TrainForwardConfig
from amplify_wm.config import ConfigError, load_config
from amplify_wm.data.reader import DataError
from amplify_wm.pretrained import CheckpointError, fingerprint, read_model_config, resolve_model_dir
from amplify_wm.training.runs import dotted, stable_config, stable_hash
from policy.evaluate import EvalPolicyConfig
from policy.experiments.config import EXPERIMENT_VERSION, ExperimentConfig, ForwardSpec, RunSpec
from policy.train import TrainInverseConfig

log = logging.getLogger(__name__)

# Evaluation fields that do not change an episode's outcome.
_EVAL_BOOKKEEPING = (
    "policy",
    "out_dir",
    "overwrite",
    "progress",
    "num_workers",
    "batch_size",
    "pack_tasks",
    "video",
    "video_episodes",
    "video_format",
    "video_fps",
    "video_scale",
    "device",
)


@dataclasses.dataclass
class ForwardPlan:
    name: str
    key: str  # its fingerprint (existing model) or the hash of its training
    model_dir: Path  # where its model is (or will be)
    train: TrainForwardConfig | None = None  # None: an existing model


@dataclasses.dataclass
class RunPlan:
    spec: RunSpec
    inverse: TrainInverseConfig
    inverse_key: str
    forward: ForwardPlan | None
    bundle_key: str
    key: str  # everything the run's result depends on, evaluation included

    @property
    def kind(self) -> str:
        return "amplify" if self.forward is not None else "bc"


def _load(cls: type, preset: str, overrides: dict[str, Any], where: str):
    try:
        return load_config(cls, preset, overrides)
    except ConfigError as err:
        raise ConfigError(f"{where}: {err}") from err


def _stage_overrides(cfg: ExperimentConfig, own: dict[str, Any], shared: dict[str, Any]) -> dict[str, Any]:
    """preset <- the experiment's data <- its shared stage overrides <- the run's own."""
    return {
        **{f"data.{k}": v for k, v in dotted(cfg.data or {}).items()},
        **dotted(shared or {}),
        **dotted(own),
        "cache_dir": cfg.cache_dir,
    }


def _tokenizer_fp(path: str) -> str:
    model_dir = resolve_model_dir(path)
    if read_model_config(model_dir)["model_type"] != "tokenizer":
        raise CheckpointError(f"tokenizer: {model_dir} holds no tokenizer")
    return fingerprint(model_dir)


def _data_tasks(data_dir: str, source: str = "metaworld") -> set[str] | None:
    """The tasks a dataset folder holds (Meta-World ``<task>.hdf5``, LIBERO ``<task>_demo.hdf5``),
    or None where it is not here."""
    from amplify_wm.data.libero import task_from_filename

    root = Path(data_dir)
    if not root.is_dir():
        return None
    return {task_from_filename(p) if source == "libero" else p.stem for p in root.glob("*.hdf5")}


def _check_tasks_in(tasks: list[str], data_dir: str, what: str, source: str = "metaworld") -> None:
    held = _data_tasks(data_dir, source)
    if held is not None:
        missing = [t for t in tasks if t not in held]
        if missing:
            raise DataError(
                f"{what}: the data at {data_dir} holds no demos of task(s) {missing} (it has {sorted(held)})"
            )


def _has_model(path: str) -> bool:
    """Whether ``path`` holds a saved model where ``resolve_model_dir`` looks (a run still training has none)."""
    try:
        resolve_model_dir(path)
    except CheckpointError:
        return False
    return True


def _plan_forward(cfg: ExperimentConfig, spec: ForwardSpec, tok_fps: dict[str, str]) -> ForwardPlan:
    if spec.path is not None:
        model_dir = resolve_model_dir(spec.path)
        meta = read_model_config(model_dir)
        if meta["model_type"] != "forward":
            raise CheckpointError(
                f"forward {spec.name!r}: {model_dir} holds a {meta['model_type']!r} model, not a forward model"
            )
        if cfg.tokenizer is not None:
            want = tok_fps[cfg.tokenizer]
            have = meta["config"].get("tokenizer_fingerprint")
            if have != want:
                raise CheckpointError(
                    f"forward {spec.name!r} at {model_dir} was trained on the codes of tokenizer "
                    f"{have}, the experiment's tokenizer {cfg.tokenizer} is {want}"
                )
        if cfg.split is not None:
            data = meta.get("data") or {}
            if data.get("tasks") is not None:
                missing = [t for t in cfg.split.held_out_tasks if t not in data["tasks"]]
                if missing:
                    raise ConfigError(
                        f"forward {spec.name!r} was trained without the videos of held-out task(s) "
                        f"{missing}: zero-shot needs them in the forward model's data"
                    )
        return ForwardPlan(spec.name, fingerprint(model_dir), model_dir)
    overrides = _stage_overrides(cfg, spec.overrides, cfg.forward_overrides)
    if cfg.tokenizer is not None:
        overrides["tokenizer"] = cfg.tokenizer
    train = _load(TrainForwardConfig, spec.config, overrides, f"forward {spec.name!r}")
    if train.tokenizer not in tok_fps:
        tok_fps[train.tokenizer] = _tokenizer_fp(train.tokenizer)
    if cfg.split is not None and train.data.tasks is not None:
        missing = [t for t in cfg.split.held_out_tasks if t not in train.data.tasks]
        if missing:
            raise ConfigError(
                f"forward {spec.name!r}: data.tasks leaves out held-out task(s) {missing}: "
                "zero-shot needs their videos in the forward model's data"
            )
    key = stable_hash({"stage": "forward", "config": stable_config(train), "tokenizer": tok_fps[train.tokenizer]})
    out = Path(cfg.stages_dir) / "forward" / key
    return ForwardPlan(spec.name, key, out / "model", dataclasses.replace(train, out_dir=str(out)))


def run_train_tasks(cfg: ExperimentConfig, spec: RunSpec) -> list[str] | None:
    """The tasks whose actions a run's inverse model sees: the split's training tasks, or the first
    ``spec.train_tasks`` of them; None without a split (every task of the data)."""
    if cfg.split is None:
        return None
    tasks = list(cfg.split.train_tasks)
    return tasks if spec.train_tasks is None else tasks[: spec.train_tasks]


def _plan_run(
    cfg: ExperimentConfig, spec: RunSpec, forwards: dict[str, ForwardPlan], tok_fps: dict[str, str], eval_key: str
) -> RunPlan:
    where = f"run {spec.name!r}"
    overrides = _stage_overrides(cfg, spec.overrides, cfg.inverse_overrides)
    if cfg.split is not None:
        tasks = run_train_tasks(cfg, spec)
        own = overrides.get("data.tasks")
        if own is not None and list(own) != tasks:
            raise ConfigError(f"{where}: data.tasks {own} conflicts with the split's training tasks {tasks}")
        overrides["data.tasks"] = tasks
    preset = _load(TrainInverseConfig, spec.inverse, overrides, where)
    forward = forwards[spec.forward] if spec.forward is not None else None
    if preset.model.use_codes:
        if forward is None:
            raise ConfigError(
                f"{where}: its inverse model reads motion codes (model.use_codes true): name a forward "
                "model (forward: <a forwards entry>)"
            )
        if cfg.tokenizer is not None:
            overrides["tokenizer"] = cfg.tokenizer
        overrides["forward"] = str(forward.model_dir)
    elif forward is not None:
        raise ConfigError(
            f"{where}: behaviour cloning (model.use_codes false) plans with no forward model: set forward null"
        )
    inverse = _load(TrainInverseConfig, spec.inverse, overrides, where)
    if inverse.model.use_codes and not inverse.tokenizer:
        raise ConfigError(f"{where}: no tokenizer (set the experiment's tokenizer)")
    tok_fp = None
    if inverse.model.use_codes:
        if inverse.tokenizer not in tok_fps:
            tok_fps[inverse.tokenizer] = _tokenizer_fp(inverse.tokenizer)
        tok_fp = tok_fps[inverse.tokenizer]
        if forward is not None and forward.train is not None and tok_fps.get(forward.train.tokenizer) != tok_fp:
            raise ConfigError(
                f"{where}: the forward model {forward.name!r} is trained with tokenizer "
                f"{forward.train.tokenizer}, the inverse model with {inverse.tokenizer}"
            )
    if inverse.data.tasks is not None and inverse.data.source in ("metaworld", "libero"):
        _check_tasks_in(list(inverse.data.tasks), inverse.data.data, where, inverse.data.source)
    inverse_key = stable_hash(
        {
            "stage": "inverse",
            "config": stable_config(inverse),
            "tokenizer": tok_fp,
            "forward": forward.key if forward and inverse.finetune_steps else None,
        }
    )
    inverse = dataclasses.replace(inverse, out_dir=str(Path(cfg.stages_dir) / "inverse" / inverse_key))
    bundle_key = stable_hash(
        {"stage": "bundle", "inverse": inverse_key, "tokenizer": tok_fp, "forward": forward.key if forward else None}
    )
    key = stable_hash({"version": EXPERIMENT_VERSION, "bundle": bundle_key, "eval": eval_key})
    return RunPlan(spec, inverse, inverse_key, forward, bundle_key, key)


def _split_eval_overrides(cfg: ExperimentConfig, eval_over: dict[str, Any]) -> dict[str, Any]:
    """The split's tasks checked against the simulator's, and its held-out tasks as the evaluated
    ones: Meta-World's ``tasks``, or LIBERO's ``libero.tasks`` (their indices in the suite)."""
    from amplify_wm.sim.metaworld_env import check_tasks

    ev = _load(EvalPolicyConfig, cfg.eval, eval_over, "eval")
    split = cfg.split
    if ev.simulator == "metaworld":
        if split is not None:
            check_tasks(split.train_tasks + split.held_out_tasks)
            eval_over["tasks"] = list(split.held_out_tasks)
        else:
            check_tasks(ev.tasks)
        return eval_over
    if split is not None:
        from policy.libero_eval import suite_task_names

        names = suite_task_names(ev.libero.suite)
        unknown = [t for t in split.train_tasks + split.held_out_tasks if t not in names]
        if unknown:
            raise ConfigError(f"split: unknown {ev.libero.suite} task(s) {unknown}; its tasks are {names}")
        eval_over["libero.tasks"] = [names.index(t) for t in split.held_out_tasks]
    return eval_over


def eval_task_keys(ev: EvalPolicyConfig) -> list[str]:
    """The evaluated tasks as the evaluation's results name them (LIBERO: ``<suite>/<task name>``)."""
    if ev.simulator == "metaworld":
        return list(ev.tasks)
    from policy.libero_eval import suite_task_names

    names = suite_task_names(ev.libero.suite)
    indices = ev.libero.tasks if ev.libero.tasks is not None else range(len(names))
    return [f"{ev.libero.suite}/{names[i]}" for i in indices]


def plan_experiment(cfg: ExperimentConfig) -> tuple[list[RunPlan], EvalPolicyConfig, str]:
    """Every stage config resolved and checked, before anything trains: (runs, evaluation, its key)."""
    if not cfg.runs:
        raise ConfigError("the experiment lists no runs (runs: [{name, method, x, inverse, forward, overrides}, ...])")
    # 1. The one evaluation config (the split's held-out tasks for zero-shot).
    eval_over = _split_eval_overrides(cfg, dotted(cfg.eval_overrides or {}))
    ev = _load(EvalPolicyConfig, cfg.eval, eval_over, "eval")
    eval_key = stable_hash(stable_config(ev, _EVAL_BOOKKEEPING))
    # 2. Forward models, then runs (each run's inverse config, its forward model and tokenizer).
    tok_fps: dict[str, str] = {}
    if cfg.tokenizer is not None:
        tok_fps[cfg.tokenizer] = _tokenizer_fp(cfg.tokenizer)
    used = {r.forward for r in cfg.runs}
    wanted = {r.forward for r in cfg.runs if cfg.selected(r.name, r.method)}
    # An existing forward model (path) that is not there yet only matters to the runs that use it:
    # with `only`, a process of the other runs (BC beside AMPLIFY) starts while it still trains.
    absent = {
        f.name
        for f in cfg.forwards
        if f.name in used and f.name not in wanted and f.path is not None and not _has_model(f.path)
    }
    forwards = {f.name: _plan_forward(cfg, f, tok_fps) for f in cfg.forwards if f.name in used - absent}
    unused = [f.name for f in cfg.forwards if f.name not in used]
    if unused:
        log.warning("forwards %s are used by no run: not trained", unused)
    if absent:
        log.info(
            "forwards %s are not there yet: their runs, not in only %s, are left out of this table",
            sorted(absent),
            cfg.only,
        )
    runs = [_plan_run(cfg, spec, forwards, tok_fps, eval_key) for spec in cfg.runs if spec.forward not in absent]
    if cfg.split is not None:
        for f in forwards.values():
            if f.train is not None and f.train.data.source in ("metaworld", "libero"):
                _check_tasks_in(cfg.split.held_out_tasks, f.train.data.data, f"forward {f.name!r}", f.train.data.source)
    # 3. Every dataset a stage trains on: its seeds must not be evaluation seeds.
    data = [r.inverse.data.data for r in runs] + [f.train.data.data for f in forwards.values() if f.train]
    ev = dataclasses.replace(ev, training_data=list(dict.fromkeys(ev.training_data + data)))
    return runs, ev, eval_key
