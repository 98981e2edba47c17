"""The policy branch's part of the main job (``amplify-wm run``): AMPLIFY vs behaviour cloning vs
the scripted expert in closed loop, on the main job's data and world model.

It is one policy experiment (``configs/experiments/main.yaml``, the machinery of ``amplify-wm
experiment policy``) with the main job's tokenizer, forward model and data filled in, so its
stages are trained once, resumed when interrupted and skipped when complete, like any
experiment's. It returns the report's sections.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

from amplify_wm.commands.main_job import reject_owned
from amplify_wm.config import load_config, to_dict
from amplify_wm.pretrained import fingerprint
from amplify_wm.report import Figure, Section, Table
from amplify_wm.training.runs import dotted, stable_hash


@dataclasses.dataclass
class MainPolicyConfig:
    """``branches.policy`` of the main job."""

    experiment: str = "configs/experiments/main.yaml"  # AMPLIFY and BC runs, their evaluation
    overrides: dict[str, Any] = dataclasses.field(default_factory=dict)  # ExperimentConfig keys over the preset
    videos: int = 4  # tasks whose rollout videos go into the report


# Set by the main job: where the models and data are, where the experiment writes.
_OWN = ("tokenizer", "forwards", "data", "stages_dir", "out_dir", "cache_dir")


def experiment_config(cfg: MainPolicyConfig, ctx):
    from policy.experiments.config import ExperimentConfig

    over = dotted(cfg.overrides)
    reject_owned(over, _OWN, "branches.policy.overrides")
    out = ctx.out_dir / "policy"
    forced = {
        "tokenizer": ctx.tokenizer,
        "forwards": [{"name": "main", "path": ctx.forward}],
        "data": {"data": ctx.data_dir, "tracks": ctx.tracks_dir, "views": list(ctx.views)},
        "stages_dir": str(out / "stages"),
        "out_dir": str(out),
        "cache_dir": ctx.cache_dir,
    }
    return load_config(ExperimentConfig, cfg.experiment, {**over, **forced})


def main_job(cfg: MainPolicyConfig, ctx) -> list[Section]:
    from policy.experiments.run import run_experiment

    exp = experiment_config(cfg, ctx)
    results_json = Path(exp.out_dir) / "results.json"
    key = stable_hash(
        {"experiment": to_dict(exp), "tokenizer": fingerprint(ctx.tokenizer), "forward": fingerprint(ctx.forward)}
    )
    ctx.run_stage("policy", key, lambda: run_experiment(exp), (results_json,))
    return sections(json.loads(results_json.read_text()), Path(exp.out_dir), cfg.videos)


def sections(results: dict, out: Path, videos: int) -> list[Section]:
    """The closed-loop table (per task, mean ± s.e.), the bar plot, rollout videos and learning curves."""
    ev = results["eval"]
    rows = list(results["runs"]) + ([results["expert"]] if results.get("expert") else [])
    tasks = results["tasks"]
    table = Table(
        ["policy", *tasks, "mean ± s.e. (%)", "rollouts"],
        [
            [
                r["method"],
                *[100 * r["tasks"][t]["success_rate"] if t in r["tasks"] else None for t in tasks],
                f"{100 * r['mean_success']:.1f} ± {100 * r['mean_stderr']:.1f}",
                r["episodes"],
            ]
            for r in rows
        ],
        f"success (%) over {ev['seeds']} seeds × camera(s) {', '.join(ev.get('cameras') or [])} per task, at most "
        f"{ev['max_env_steps']} simulator steps; every row on the same seeds, disjoint from the training seeds",
    )
    figures = [Figure(out / "results.png", "mean success: AMPLIFY vs BC, the scripted expert dashed")]
    by_kind = {r["kind"]: r for r in results["runs"]}
    for kind in ("amplify", "bc"):
        run = by_kind.get(kind)
        if run is None:
            continue
        folder = Path(run["eval_results"]).parent / "videos"
        for task in tasks[:videos]:
            path = folder / f"{task}.gif"
            if path.is_file():
                figures.append(
                    Figure(path, f"{run['method']}, {task}: rollouts (predicted tracks drawn; green border = success)")
                )
        for curve in sorted(Path(run["inverse"]).glob("*/learning_curves.png")):
            figures.append(Figure(curve, f"{run['method']} inverse model, {curve.parent.name}: learning curves"))
    text = [
        f"Closed loop in MuJoCo: {len(tasks)} Meta-World tasks, {ev['seeds']} held-out seeds each. AMPLIFY is "
        "the inverse model acting on the forward model's motion tokens; BC is the same model without them; "
        "the scripted expert is the reference on the same seeds. Success = the task's success flag at any step."
    ]
    return [Section("Policy: AMPLIFY vs behaviour cloning in closed loop", text=text, tables=[table], figures=figures)]
