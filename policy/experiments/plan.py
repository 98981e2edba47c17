"""``amplify-wm experiment policy``: the paper's data splits as experiments, one config each.

An experiment lists its runs. A run is one policy: which forward model it plans with (an existing
one, or one trained here with data overrides; none for behaviour cloning), which inverse model
it trains (a ``train inverse`` preset and overrides), and every run of the experiment is then
evaluated in the *same* evaluation config, on the same seeds, beside the scripted expert.

    amplify-wm experiment policy --config configs/experiments/in_distribution.yaml
    amplify-wm experiment policy --config configs/experiments/few_shot.yaml
    amplify-wm experiment policy --config configs/experiments/zero_shot.yaml
    amplify-wm experiment policy --config configs/experiments/video_scaling.yaml

Procedure (``run_experiment``):

1. Resolve and check everything before anything trains: every stage config (preset <- the
   experiment's shared overrides <- the run's overrides; an unknown key is an error), the split's
   tasks (known to Meta-World, present in the data, held-out disjoint from training), the frozen
   tokenizer and the forward models named by path.
2. Per run, what is missing is trained by the stage functions themselves (``train_forward``,
   ``train_inverse``), then bundled (``save_bundle``) and evaluated (``evaluate_policy``).
3. The scripted expert on the same evaluation config, as the reference row.
4. ``results.json``, ``results.md`` (success per task, mean +- standard error, episodes) and
   ``results.png`` in ``out_dir``.

Skipping and resuming. Each trained stage lives in ``<stages_dir>/<forward|inverse|bundles>/<key>``,
where the key hashes everything its result depends on (the resolved config, minus bookkeeping
such as ``out_dir`` and ``train.num_workers``, and the fingerprints of the frozen models it
reads). A changed config is a new key, hence a new folder: nothing is overwritten, and the same
stage in two experiments (few-shot's AMPLIFY on 2 demos is video scaling's "all videos") is
trained once. A stage folder is complete when its ``stage.json`` holds its key; an incomplete
one is resumed by the stage itself (``train.resume``). A run is complete when
``<out_dir>/runs/<name>.json`` (written atomically after its evaluation) holds the run's key;
a complete run is skipped without loading any model. The evaluation resumes per task on its own
(``evaluate_policy``). Run one experiment at a time per ``stages_dir``.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import re
import statistics
import time
from pathlib import Path
from typing import Any

from amplify_wm.config import ConfigError, atomic_path, atomic_write_text, load_config, save_config, to_dict
from amplify_wm.data.libero import LIBERO_FPS
from amplify_wm.data.reader import DataError
from amplify_wm.stages.common import dotted, stable_config, stable_hash, train_once
from amplify_wm.stages.forward import TrainForwardConfig, fingerprint, train_forward
from amplify_wm.stages.tokenizer import resolve_model_dir
from amplify_wm.training.checkpoint import CheckpointError, read_model_config
from policy.evaluate import EvalPolicyConfig, evaluate_policy
from policy.bundle import save_bundle
from policy.train import TrainInverseConfig, train_inverse

log = logging.getLogger(__name__)

EXPERIMENT_VERSION = 1
EXPERT = "expert"
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
# Evaluation fields that do not change an episode's outcome.
_EVAL_BOOKKEEPING = ("policy", "out_dir", "overwrite", "progress", "num_workers", "batch_size", "pack_tasks", "video",
                     "video_episodes", "video_format", "video_fps", "video_scale", "device")  # fmt: skip


@dataclasses.dataclass
class ForwardSpec:
    """A forward model a run can plan with: an existing one (``path``) or one trained here (``config``)."""

    name: str = ""  # how runs refer to it
    path: str | None = None  # an existing forward model (run folder or model dir), used as it is
    config: str | None = None  # or a `train forward` preset to train from, with `overrides` on top
    overrides: dict[str, Any] = dataclasses.field(default_factory=dict)  # dotted (or nested) TrainForwardConfig keys

    def __post_init__(self):
        if not _NAME.match(self.name or ""):
            raise ValueError(f"forwards: name must be letters, digits, '_', '-', '.', got {self.name!r}")
        if (self.path is None) == (self.config is None):
            raise ValueError(f"forward {self.name!r}: set exactly one of path (an existing model) and config "
                             "(a train-forward preset to train from)")  # fmt: skip
        if self.path is not None and self.overrides:
            raise ValueError(f"forward {self.name!r}: overrides apply to a model trained here (config), not to "
                             f"the existing model at {self.path}")  # fmt: skip


@dataclasses.dataclass
class RunSpec:
    """One policy of the experiment: an inverse model (AMPLIFY with a forward model, or BC without)."""

    name: str = ""  # its folder and row name ('expert' is the reference row's)
    method: str = ""  # the series in table and plot (e.g. AMPLIFY, BC); default: the name
    x: str = ""  # the condition on the plot's x axis (e.g. "2" demos per task)
    inverse: str = ""  # the `train inverse` preset (configs/inverse/*.yaml)
    forward: str | None = None  # a `forwards` entry for AMPLIFY (model.use_codes true); null for BC
    overrides: dict[str, Any] = dataclasses.field(default_factory=dict)  # dotted (or nested) TrainInverseConfig keys
    # With a split: the inverse model sees the actions of the first n of split.train_tasks only
    # (nested subsets, for a curve over the number of training tasks); null = all of them.
    train_tasks: int | None = None

    def __post_init__(self):
        if self.train_tasks is not None and self.train_tasks < 1:
            raise ValueError(f"run {self.name!r}: train_tasks must be >= 1 (the first n of split.train_tasks), "
                             f"got {self.train_tasks}")  # fmt: skip
        if not _NAME.match(self.name or "") or self.name == EXPERT:
            raise ValueError(f"runs: name must be letters, digits, '_', '-', '.' and not {EXPERT!r}, got {self.name!r}")
        if not self.inverse:
            raise ValueError(f"run {self.name!r}: inverse must name a train-inverse preset")
        self.method = self.method or self.name


@dataclasses.dataclass
class SplitConfig:
    """A task split (zero-shot): inverse models see the actions of ``train_tasks`` only and are
    evaluated on ``held_out_tasks``; forward models keep the videos of all tasks."""

    train_tasks: list[str] = dataclasses.field(default_factory=list)
    held_out_tasks: list[str] = dataclasses.field(default_factory=list)

    def __post_init__(self):
        if not self.train_tasks and self.held_out_tasks:
            raise ValueError(f"split holds out every task ({self.held_out_tasks}): the inverse models would have no "
                             "actions to train on; list the training tasks in split.train_tasks")  # fmt: skip
        for name in ("train_tasks", "held_out_tasks"):
            tasks = getattr(self, name)
            if not tasks or len(set(tasks)) != len(tasks):
                raise ValueError(f"split.{name} must be a non-empty list without duplicates, got {tasks}")
        both = sorted(set(self.train_tasks) & set(self.held_out_tasks))
        if both:
            raise ValueError(f"split: held-out task(s) {both} are also training tasks; a zero-shot split needs "
                             "disjoint train_tasks and held_out_tasks")  # fmt: skip


@dataclasses.dataclass
class ExperimentConfig:
    """``amplify-wm experiment policy``: train what is missing, bundle, evaluate, tabulate and plot."""

    name: str = "experiment"
    description: str = ""  # one line above the table: what the experiment measures
    # The frozen tokenizer of every forward model trained here and of every AMPLIFY inverse model
    # (null = each preset's own).
    tokenizer: str | None = None
    data: dict[str, Any] | None = None  # DataConfig keys set in every stage
    forward_overrides: dict[str, Any] | None = None  # on every forward trained here
    inverse_overrides: dict[str, Any] | None = None  # on every inverse model
    forwards: list[ForwardSpec] = dataclasses.field(default_factory=list)
    runs: list[RunSpec] = dataclasses.field(default_factory=list)
    split: SplitConfig | None = None  # a task split (zero-shot); null = every task in training and evaluation
    eval: str = "configs/eval/avdc.yaml"  # the one evaluation config of every run (`eval policy` preset)
    eval_overrides: dict[str, Any] | None = None  # EvalPolicyConfig keys
    expert: bool = True  # the scripted expert on the same seeds, as the reference row
    # Train and evaluate only these runs (names or methods; 'expert' for the expert's row) and
    # tabulate the others' records where they exist: one experiment split over processes that
    # write into one out_dir (`--only '["BC", "expert"]'` beside `--only '["AMPLIFY"]'`), the
    # whole table once the last finishes. null = every run.
    only: list[str] | None = None
    x_label: str = "condition"  # the plot's x axis (what RunSpec.x means)
    stages_dir: str = "runs/experiments/stages"  # trained stages, keyed by content, shared between experiments
    cache_dir: str = "runs/cache"  # the stages' caches (codes, plans, frozen-encoder tokens)
    out_dir: str = "runs/experiments/experiment"

    def __post_init__(self):
        for what, items in (("runs", self.runs), ("forwards", self.forwards)):
            names = [item.name for item in items]
            dup = sorted({n for n in names if names.count(n) > 1})
            if dup:
                raise ValueError(f"{what}: duplicate name(s) {dup}")
        known = {f.name for f in self.forwards}
        for run in self.runs:
            if run.forward is not None and run.forward not in known:
                raise ValueError(f"run {run.name!r}: forward {run.forward!r} is not in forwards {sorted(known)}")
        for key in ("policy", "out_dir"):
            if key in (self.eval_overrides or {}):
                raise ValueError(f"eval_overrides.{key}: set by the experiment for each run")
        for run in self.runs:
            if run.train_tasks is not None and self.split is None:
                raise ValueError(f"run {run.name!r}: train_tasks ({run.train_tasks}) counts split.train_tasks, but "
                                 "the experiment has no split")  # fmt: skip
            if run.train_tasks is not None and run.train_tasks > len(self.split.train_tasks):
                raise ValueError(f"run {run.name!r}: train_tasks ({run.train_tasks}) exceeds the split's "
                                 f"{len(self.split.train_tasks)} training tasks")  # fmt: skip
        if self.split is not None and {"tasks", "libero.tasks"} & set(dotted(self.eval_overrides or {})):
            raise ValueError("eval_overrides.tasks conflicts with split: the held-out tasks are evaluated")
        if self.only is not None:
            known = {r.name for r in self.runs} | {r.method for r in self.runs} | {EXPERT}
            unknown = [o for o in self.only if o not in known]
            if unknown or not self.only:
                raise ValueError(f"only: {unknown or 'empty'}; each must be a run's name or method, or "
                                 f"{EXPERT!r} (known: {sorted(known)})")  # fmt: skip

    def selected(self, name: str, method: str | None = None) -> bool:
        """Whether this process trains and evaluates the run (``only``)."""
        return self.only is None or name in self.only or method in self.only


# ---------------------------------------------------------------------- resolved plan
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
    return {**{f"data.{k}": v for k, v in dotted(cfg.data or {}).items()}, **dotted(shared or {}), **dotted(own),
            "cache_dir": cfg.cache_dir}  # fmt: skip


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
            raise DataError(f"{what}: the data at {data_dir} holds no demos of task(s) {missing} (it has "
                            f"{sorted(held)})")  # fmt: skip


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
            raise CheckpointError(f"forward {spec.name!r}: {model_dir} holds a {meta['model_type']!r} model, not a "
                                  "forward model")  # fmt: skip
        if cfg.tokenizer is not None:
            want = tok_fps[cfg.tokenizer]
            have = meta["config"].get("tokenizer_fingerprint")
            if have != want:
                raise CheckpointError(f"forward {spec.name!r} at {model_dir} was trained on the codes of tokenizer "
                                      f"{have}, the experiment's tokenizer {cfg.tokenizer} is {want}")  # fmt: skip
        if cfg.split is not None:
            data = (meta.get("data") or {})
            if data.get("tasks") is not None:
                missing = [t for t in cfg.split.held_out_tasks if t not in data["tasks"]]
                if missing:
                    raise ConfigError(f"forward {spec.name!r} was trained without the videos of held-out task(s) "
                                      f"{missing}: zero-shot needs them in the forward model's data")  # fmt: skip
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
            raise ConfigError(f"forward {spec.name!r}: data.tasks leaves out held-out task(s) {missing}: "
                              "zero-shot needs their videos in the forward model's data")  # fmt: skip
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


def _plan_run(cfg: ExperimentConfig, spec: RunSpec, forwards: dict[str, ForwardPlan], tok_fps: dict[str, str],
              eval_key: str) -> RunPlan:  # fmt: skip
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
            raise ConfigError(f"{where}: its inverse model reads motion codes (model.use_codes true): name a forward "
                              "model (forward: <a forwards entry>)")  # fmt: skip
        if cfg.tokenizer is not None:
            overrides["tokenizer"] = cfg.tokenizer
        overrides["forward"] = str(forward.model_dir)
    elif forward is not None:
        raise ConfigError(f"{where}: behaviour cloning (model.use_codes false) plans with no forward model: set "
                          "forward null")  # fmt: skip
    inverse = _load(TrainInverseConfig, spec.inverse, overrides, where)
    if inverse.model.use_codes and not inverse.tokenizer:
        raise ConfigError(f"{where}: no tokenizer (set the experiment's tokenizer)")
    tok_fp = None
    if inverse.model.use_codes:
        if inverse.tokenizer not in tok_fps:
            tok_fps[inverse.tokenizer] = _tokenizer_fp(inverse.tokenizer)
        tok_fp = tok_fps[inverse.tokenizer]
        if forward is not None and forward.train is not None and tok_fps.get(forward.train.tokenizer) != tok_fp:
            raise ConfigError(f"{where}: the forward model {forward.name!r} is trained with tokenizer "
                              f"{forward.train.tokenizer}, the inverse model with {inverse.tokenizer}")  # fmt: skip
    if inverse.data.tasks is not None and inverse.data.source in ("metaworld", "libero"):
        _check_tasks_in(list(inverse.data.tasks), inverse.data.data, where, inverse.data.source)
    inverse_key = stable_hash({"stage": "inverse", "config": stable_config(inverse), "tokenizer": tok_fp,
                         "forward": forward.key if forward and inverse.finetune_steps else None})  # fmt: skip
    inverse = dataclasses.replace(inverse, out_dir=str(Path(cfg.stages_dir) / "inverse" / inverse_key))
    bundle_key = stable_hash({"stage": "bundle", "inverse": inverse_key, "tokenizer": tok_fp,
                        "forward": forward.key if forward else None})  # fmt: skip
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
    absent = {f.name for f in cfg.forwards if f.name in used and f.name not in wanted and f.path is not None
              and not _has_model(f.path)}  # fmt: skip
    forwards = {f.name: _plan_forward(cfg, f, tok_fps) for f in cfg.forwards if f.name in used - absent}
    unused = [f.name for f in cfg.forwards if f.name not in used]
    if unused:
        log.warning("forwards %s are used by no run: not trained", unused)
    if absent:
        log.info("forwards %s are not there yet: their runs, not in only %s, are left out of this table",
                 sorted(absent), cfg.only)  # fmt: skip
    runs = [_plan_run(cfg, spec, forwards, tok_fps, eval_key) for spec in cfg.runs if spec.forward not in absent]
    if cfg.split is not None:
        for f in forwards.values():
            if f.train is not None and f.train.data.source in ("metaworld", "libero"):
                _check_tasks_in(cfg.split.held_out_tasks, f.train.data.data, f"forward {f.name!r}", f.train.data.source)
    # 3. Every dataset a stage trains on: its seeds must not be evaluation seeds.
    data = [r.inverse.data.data for r in runs] + [f.train.data.data for f in forwards.values() if f.train]
    ev = dataclasses.replace(ev, training_data=list(dict.fromkeys(ev.training_data + data)))
    return runs, ev, eval_key


# ---------------------------------------------------------------------- stages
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
    return {"tasks": tasks, "mean_success": result["mean_success"], "mean_stderr": result["mean_stderr"],
            "episodes": result["episodes"], "per_camera": result.get("per_camera", {})}  # fmt: skip


def _evaluate(cfg: ExperimentConfig, ev: EvalPolicyConfig, name: str, policy: str, key: str, extra: dict) -> dict:
    """One row: reused when complete, else evaluated and recorded atomically."""
    rec = _read_record(cfg, name, key)
    if rec is not None:
        log.info("%s: complete (%s), skipped", name, _record_path(cfg, name))
        return {**rec, "reused": True}
    t0 = time.perf_counter()
    out = Path(cfg.out_dir) / "eval" / name
    result = evaluate_policy(dataclasses.replace(ev, policy=policy, out_dir=str(out)))
    rec = {"key": key, "name": name, **extra, "policy": policy, "eval_results": str(out / "results.json"),
           "eval_seconds": time.perf_counter() - t0, **_summary(result)}  # fmt: skip
    atomic_write_text(_record_path(cfg, name), json.dumps(rec, indent=2))
    return {**rec, "reused": False}


# ---------------------------------------------------------------------- the command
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
        extra = {"method": run.spec.method, "x": run.spec.x, "kind": run.kind, "train_tasks": run.inverse.data.tasks,
                 "inverse": run.inverse.out_dir, "forward": str(run.forward.model_dir) if run.forward else None}  # fmt: skip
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
    expert = None
    expert_key = stable_hash({"version": EXPERIMENT_VERSION, "expert": eval_key})
    if cfg.expert and cfg.selected(EXPERT):
        expert = _evaluate(cfg, ev, EXPERT, EXPERT, expert_key, {"method": "scripted expert", "x": "", "kind": "expert"})
    elif cfg.expert and (rec := _read_record(cfg, EXPERT, expert_key)) is not None:
        expert = {**rec, "reused": True}
    # 4. The table, its JSON and the plot.
    results = {"version": EXPERIMENT_VERSION, "name": cfg.name, "description": cfg.description,
               "x_label": cfg.x_label, "tasks": eval_task_keys(ev),
               "split": to_dict(cfg.split) if cfg.split else None,
               "eval": {k: v for k, v in to_dict(ev).items() if k not in ("policy", "out_dir")},
               "runs": rows, "expert": expert, "seconds": time.perf_counter() - t0}  # fmt: skip
    atomic_write_text(out / "results.json", json.dumps(results, indent=2))
    atomic_write_text(out / "results.md", results_table(results))
    plot_results(results, out / "results.png")
    return {"out_dir": str(out), "results": str(out / "results.json"),
            "runs": {r["name"]: {"mean_success": r["mean_success"], "mean_stderr": r["mean_stderr"],
                                 "reused": r["reused"]} for r in rows + ([expert] if expert else [])}}  # fmt: skip


# ---------------------------------------------------------------------- table and plot
def _pct(p: float) -> str:
    return "-" if p is None or math.isnan(p) else f"{100 * p:.1f}"


def short_task_names(tasks: list[str]) -> list[str]:
    """Column labels: without the suite prefix and the words every task name shares at its start and
    end (LIBERO-Object's ``libero_object/pick_up_the_milk_and_place_it_in_the_basket`` -> ``milk``)."""
    names = [t.split("/", 1)[-1] for t in tasks]
    if len(names) < 2:
        return names
    words = [n.split("_") for n in names]
    head = 0
    while all(len(w) > head + 1 and w[head] == words[0][head] for w in words):
        head += 1
    tail = 0
    while all(len(w) > head + tail + 1 and w[-1 - tail] == words[0][-1 - tail] for w in words):
        tail += 1
    short = ["_".join(w[head : len(w) - tail]) for w in words]
    return short if len(set(short)) == len(short) else names


def results_table(results: dict) -> str:
    """The paper's layout: one row per policy, success (%) per task, mean +- standard error, episodes."""
    tasks = results["tasks"]
    ev = results["eval"]
    cams = ev.get("cameras") or ["the bundle's cameras"]
    lines = [f"# {results['name']}", ""]
    if results["description"]:
        lines += [results["description"], ""]
    if ev.get("simulator") == "libero":
        lib = ev["libero"]
        first, n = lib["first_init"], lib["episodes"]
        lines += [f"Success (%) per {lib['suite']} task from its init states {first}-{first + n - 1} ({n} per task), "
                  f"{lib['settle_steps']} settling steps, at most {lib['max_env_steps']} control steps; mean over tasks "
                  "+- its standard error (the task rates' binomial errors combined). Every row from the same init "
                  "states.", ""]  # fmt: skip
    else:
        lines += [f"Success (%) over {ev['seeds']} seeds x {len(cams)} camera(s) ({', '.join(cams)}) per task, seed "
                  f"base {ev['seed_base']}, at most {ev['max_env_steps']} simulator steps; mean over tasks +- its "
                  "standard error (the task rates' binomial errors combined). Every row on the same seeds.", ""]  # fmt: skip
    if results.get("split"):
        s = results["split"]
        counts = sorted({len(r["train_tasks"]) for r in results["runs"] if r.get("train_tasks")})
        which = (f"the actions of the first {' / '.join(map(str, counts))} (per run) of"
                 if counts and counts != [len(s["train_tasks"])] else "the actions of")  # fmt: skip
        lines += [f"Inverse models trained on {which} {', '.join(s['train_tasks'])}; evaluated on the "
                  f"held-out {', '.join(s['held_out_tasks'])} (forward models on the videos of all tasks).", ""]  # fmt: skip
    head = ["run", "method", results["x_label"], *short_task_names(tasks), "mean ± s.e.", "episodes"]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    rows = list(results["runs"]) + ([results["expert"]] if results.get("expert") else [])
    for r in rows:
        cells = [r["name"], r["method"], str(r.get("x", "")),
                 *[_pct(r["tasks"][t]["success_rate"]) if t in r["tasks"] else "-" for t in tasks],
                 f"{_pct(r['mean_success'])} ± {_pct(r['mean_stderr'])}", str(r["episodes"])]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    # Several runs of one method and condition (training seeds): their mean, and their spread.
    groups = _groups(results["runs"])
    for (method, x), same in groups.items():
        if len(same) > 1:
            per_task = [statistics.mean(r["tasks"][t]["success_rate"] for r in same) if all(t in r["tasks"] for r in same)
                        else None for t in tasks]  # fmt: skip
            means = [r["mean_success"] for r in same]
            cells = [f"*mean of {len(same)} runs*", method, x, *[_pct(v) for v in per_task],
                     f"{_pct(statistics.mean(means))} ± {_pct(statistics.stdev(means))} (s.d. over runs)",
                     str(sum(r["episodes"] for r in same))]  # fmt: skip
            lines.append("| " + " | ".join(cells) + " |")
    diffs = method_differences(results["runs"])
    if diffs:
        lines += ["", "Differences over training seeds (mean success, points; 'beyond the spread' = the difference "
                  "exceeds the larger of the two methods' standard deviations over their runs):", "",
                  f"| {results['x_label']} | methods | difference | ratio | s.d. over runs | runs | beyond the spread |",
                  "|---|---|---|---|---|---|---|"]  # fmt: skip
        for d in diffs:
            ratio = "-" if d["ratio"] is None else f"{d['ratio']:.2f}×"
            lines.append(f"| {d['x']} | {d['a']} − {d['b']} | {100 * d['difference']:+.1f} | {ratio} | "
                         f"{_pct(d['sd_a'])} / {_pct(d['sd_b'])} | {d['runs_a']} / {d['runs_b']} | "
                         f"{'yes' if d['beyond_spread'] else 'no'} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def _groups(rows: list[dict]) -> dict[tuple[str, str], list[dict]]:
    groups: dict[tuple[str, str], list[dict]] = {}
    for r in rows:
        groups.setdefault((r["method"], str(r.get("x", ""))), []).append(r)
    return groups


def method_differences(rows: list[dict]) -> list[dict]:
    """Per condition, the first-listed method against each other one, where both have >= 2 runs
    (training seeds): the difference and ratio of their mean success, each one's standard deviation
    over its runs, and whether the difference exceeds the larger of the two."""
    groups = _groups(rows)
    methods = list(dict.fromkeys(r["method"] for r in rows))
    out = []
    for x in dict.fromkeys(str(r.get("x", "")) for r in rows):
        for b in methods[1:]:
            ra, rb = groups.get((methods[0], x), []), groups.get((b, x), [])
            if len(ra) < 2 or len(rb) < 2:
                continue
            ma, mb = (statistics.mean(r["mean_success"] for r in g) for g in (ra, rb))
            sa, sb = (statistics.stdev(r["mean_success"] for r in g) for g in (ra, rb))
            out.append({"x": x, "a": methods[0], "b": b, "difference": ma - mb, "ratio": ma / mb if mb > 0 else None,
                        "sd_a": sa, "sd_b": sb, "runs_a": len(ra), "runs_b": len(rb),
                        "beyond_spread": abs(ma - mb) > max(sa, sb)})  # fmt: skip
    return out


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
    groups = _groups(rows)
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
