"""The experiment config: its runs, the forward models they plan with, and the task split.

amplify-wm experiment policy --config configs/experiments/few_shot.yaml   (policy.experiments)
"""

from __future__ import annotations

import dataclasses
import re
from typing import Any

from amplify_wm.training.runs import dotted

EXPERIMENT_VERSION = 1
EXPERT = "expert"
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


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
            raise ValueError(
                f"forward {self.name!r}: set exactly one of path (an existing model) and config "
                "(a train-forward preset to train from)"
            )
        if self.path is not None and self.overrides:
            raise ValueError(
                f"forward {self.name!r}: overrides apply to a model trained here (config), not to "
                f"the existing model at {self.path}"
            )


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
            raise ValueError(
                f"run {self.name!r}: train_tasks must be >= 1 (the first n of split.train_tasks), "
                f"got {self.train_tasks}"
            )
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
            raise ValueError(
                f"split holds out every task ({self.held_out_tasks}): the inverse models would have no "
                "actions to train on; list the training tasks in split.train_tasks"
            )
        for name in ("train_tasks", "held_out_tasks"):
            tasks = getattr(self, name)
            if not tasks or len(set(tasks)) != len(tasks):
                raise ValueError(f"split.{name} must be a non-empty list without duplicates, got {tasks}")
        both = sorted(set(self.train_tasks) & set(self.held_out_tasks))
        if both:
            raise ValueError(
                f"split: held-out task(s) {both} are also training tasks; a zero-shot split needs "
                "disjoint train_tasks and held_out_tasks"
            )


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
                raise ValueError(
                    f"run {run.name!r}: train_tasks ({run.train_tasks}) counts split.train_tasks, but "
                    "the experiment has no split"
                )
            if run.train_tasks is not None and run.train_tasks > len(self.split.train_tasks):
                raise ValueError(
                    f"run {run.name!r}: train_tasks ({run.train_tasks}) exceeds the split's "
                    f"{len(self.split.train_tasks)} training tasks"
                )
        if self.split is not None and {"tasks", "libero.tasks"} & set(dotted(self.eval_overrides or {})):
            raise ValueError("eval_overrides.tasks conflicts with split: the held-out tasks are evaluated")
        if self.only is not None:
            known = {r.name for r in self.runs} | {r.method for r in self.runs} | {EXPERT}
            unknown = [o for o in self.only if o not in known]
            if unknown or not self.only:
                raise ValueError(
                    f"only: {unknown or 'empty'}; each must be a run's name or method, or "
                    f"{EXPERT!r} (known: {sorted(known)})"
                )

    def selected(self, name: str, method: str | None = None) -> bool:
        """Whether this process trains and evaluates the run (``only``)."""
        return self.only is None or name in self.only or method in self.only
