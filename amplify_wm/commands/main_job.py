"""``amplify-wm run``: the whole pipeline on the embedded default, one command, one report.

Meta-World demos -> tracks (``sim`` ground truth and ``opencv``) -> the motion tokenizer -> the
forward model and the regression baseline -> every installed branch (``policy``: inverse
dynamics, AMPLIFY vs BC vs the scripted expert in closed loop; ``video``: motion-conditioned vs
text-only video diffusion) -> ``<out_dir>/report/report.html`` (+ ``report.md``).

Each stage is recorded in ``<out_dir>/main_job.json`` with the key of everything it depends on
(its resolved config and the fingerprints of the models it reads): a stage whose key and outputs
are unchanged is skipped, a training that was interrupted resumes from its newest checkpoint
(``train_once``), and one whose config changed is trained anew. Wall time and peak memory are
recorded per stage.

The branches (``policy/``, ``video_diffusion/``) take part through the ``amplify_wm.commands`` entry
points (``amplify_wm.extensions``): a module there with ``MAIN_JOB_NAME``, ``main_job_config(spec)
-> its config`` (checked before anything runs) and ``main_job(config, ctx) -> [Section]`` is run
when ``MainConfig.branches`` names it; this module never imports a branch by name.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import resource
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from amplify_wm.commands import main_report
from amplify_wm.config import ConfigError, atomic_write_text, load_config, save_config
from amplify_wm.extensions import branch_commands
from amplify_wm.pretrained import fingerprint
from amplify_wm.sim.record import MetaWorldDataConfig
from amplify_wm.tracks.preprocess import TracksConfig
from amplify_wm.training.runs import dotted, stable_config, stable_hash, train_once, train_side_by_side

log = logging.getLogger(__name__)

MAIN_JOB_VERSION = 1


@dataclasses.dataclass
class StagePreset:
    """One stage of the main job: its command's preset and the fields that differ from it."""

    config: str  # a YAML preset of that stage's train command (e.g. configs/tokenizer/tiny.yaml)
    overrides: dict[str, Any] = dataclasses.field(default_factory=dict)  # dotted or nested keys over the preset


def _preset(config: str, **overrides) -> Callable[[], StagePreset]:
    return lambda: StagePreset(config, dict(overrides))


@dataclasses.dataclass
class MainConfig:
    """``amplify-wm run``: demos -> tracks -> tokenizer -> forward model + regressor -> policy and
    video branches -> one HTML report. Stages that are complete and unchanged are skipped."""

    out_dir: str = "runs/main"  # everything below is written here (report: <out_dir>/report/report.html)
    data: MetaWorldDataConfig = dataclasses.field(
        default_factory=lambda: MetaWorldDataConfig(out_dir="runs/main/data/metaworld", episodes=3)
    )
    # Template for every tracker in `trackers`; each writes to <tracks.out_dir>/<tracker>.
    tracks: TracksConfig = dataclasses.field(
        default_factory=lambda: TracksConfig(data="runs/main/data/metaworld", out_dir="runs/main/tracks")
    )
    trackers: list[str] = dataclasses.field(default_factory=lambda: ["sim", "opencv"])  # the first is the reference
    hide_static: bool = False  # the tracks GIF: hide points that do not move
    # The world model, each trained on the main job's data and sim tracks (data.data, data.tracks,
    # out_dir and the forward model's tokenizer are set by the main job).
    tokenizer: StagePreset = dataclasses.field(default_factory=_preset("configs/tokenizer/tiny.yaml"))
    forward: StagePreset = dataclasses.field(default_factory=_preset("configs/forward/tiny.yaml"))
    regressor: StagePreset = dataclasses.field(default_factory=_preset("configs/regressor/tiny.yaml"))
    side_by_side: bool = True  # train the forward model and the regressor at once, one process and thread each
    # Branch name -> its own main-job config (each branch documents and checks its keys); {} = its
    # defaults. A branch left out is not run; a name no installed branch answers to is an error.
    branches: dict[str, dict[str, Any]] = dataclasses.field(default_factory=lambda: {"policy": {}, "video": {}})
    title: str = "amplify-wm: the main job"

    def __post_init__(self):
        if not self.trackers or self.trackers[0] != "sim":
            raise ValueError(f"trackers must start with the reference 'sim', got {self.trackers}")
        for name, spec in self.branches.items():
            if not isinstance(spec, dict):
                raise ValueError(f"branches.{name} must be a mapping of that branch's main-job fields, got {spec!r}")

    @property
    def tracks_dir(self) -> Path:  # the reference tracks every model trains on
        return Path(self.tracks.out_dir) / "sim"


@dataclasses.dataclass
class MainContext:
    """What a branch's ``main_job`` gets: where things are, and the one way to run a stage."""

    out_dir: Path
    data_dir: str  # the Meta-World demos (one <task>.hdf5 per task)
    tracks_dir: str  # their sim tracks
    views: list[str]  # the cameras recorded
    tokenizer: str  # model directories of the world model
    forward: str
    regressor: str
    cache_dir: str
    data_key: str  # the key of the data and tracks (a stage trained on them includes it in its own)
    run_stage: Callable[..., Any]  # run_stage(name, key, fn, outputs=()) -> fn's result, or the recorded one

    def data_overrides(self) -> dict[str, Any]:
        """The ``data.*`` fields that point any stage at the main job's data."""
        return {"data.data": self.data_dir, "data.tracks": self.tracks_dir, "data.views": list(self.views)}


# ---------------------------------------------------------------------- stage bookkeeping
def _peak_rss_mb() -> dict[str, float]:
    """Peak resident memory so far (Linux reports KiB): this process, and its largest finished child."""
    return {
        "self": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "children": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024,
    }


class StageLog:
    """``<out_dir>/main_job.json``: per stage its key, outputs, result, wall time and peak memory."""

    def __init__(self, path: Path):
        self.path = path
        self.records: dict[str, dict] = {}
        if path.is_file():
            try:
                self.records = json.loads(path.read_text()).get("stages", {})
            except json.JSONDecodeError:
                log.warning("%s is not valid JSON: every stage is checked anew", path)
        self.ran: list[str] = []

    def run(self, name: str, key: str, fn: Callable[[], Any], outputs: tuple[str | Path, ...] = ()) -> Any:
        rec = self.records.get(name)
        if rec and rec.get("key") == key and all(Path(p).exists() for p in rec.get("outputs", [])):
            log.info("main job: %s is complete and unchanged, skipped", name)
            rec["skipped"] = True
            return rec["result"]
        log.info("main job: %s ...", name)
        t0 = time.perf_counter()
        result = fn()
        self.records[name] = {
            "key": key,
            "outputs": [str(p) for p in outputs],
            "result": result,
            "skipped": False,
            "seconds": round(time.perf_counter() - t0, 1),
            "peak_rss_mb": _peak_rss_mb(),
        }
        self.ran.append(name)
        self.save()
        log.info("main job: %s done in %.0f s", name, self.records[name]["seconds"])
        return result

    def save(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(
            self.path, json.dumps({"version": MAIN_JOB_VERSION, "stages": self.records}, indent=2, default=str)
        )


def reject_owned(overrides: dict[str, Any], owned, where: str, values: dict[str, Any] | None = None) -> None:
    """A main-job section's dotted ``overrides`` may not set what the main job sets itself: a key
    equal to an ``owned`` one or under it (``data`` owns ``data.tasks``). With ``values``, setting
    a key to exactly the main job's value is allowed."""
    owned = list(owned)
    clash = sorted(
        k
        for k in overrides
        if any(k == o or k.startswith(o + ".") for o in owned)
        and not (values is not None and k in values and overrides[k] == values[k])
    )
    if clash:
        raise ConfigError(f"{where} sets {clash}, which the main job sets itself (it sets {sorted(owned)})")


def _load_stage(cls: type, preset: StagePreset, forced: dict[str, Any], where: str):
    """preset <- its overrides <- what the main job must set (data paths, out_dir): the typed config."""
    own = dotted(preset.overrides)
    reject_owned(own, forced, f"{where}.overrides", values=forced)
    try:
        return load_config(cls, preset.config, {**own, **forced})
    except ConfigError as err:
        raise ConfigError(f"{where}: {err}") from err


def _branches() -> dict[str, Any]:
    """Installed branches with a main-job part: ``MAIN_JOB_NAME`` -> its commands module."""
    return {m.MAIN_JOB_NAME: m for m in set(branch_commands().values()) if hasattr(m, "MAIN_JOB_NAME")}


# ---------------------------------------------------------------------- the job
@dataclasses.dataclass
class _StageConfigs:
    """Every stage's typed config, loaded (and so checked) before anything runs."""

    branches: dict[str, Any]  # installed branch name -> its commands module
    branch_cfgs: dict[str, Any]
    tokenizer: Any
    forward: Any
    regressor: Any
    views: list[str]
    cache: str


def _stage_configs(cfg: MainConfig, out: Path) -> _StageConfigs:
    from amplify_wm.commands.forward import TrainForwardConfig, TrainRegressorConfig
    from amplify_wm.commands.tokenizer import TrainTokenizerConfig

    branches = _branches()
    unknown = sorted(set(cfg.branches) - set(branches))
    if unknown:
        raise ConfigError(
            f"branches: no installed branch is called {unknown} (installed: {sorted(branches)}); "
            "is the package installed (pip install -e .)?"
        )
    branch_cfgs = {name: branches[name].main_job_config(spec) for name, spec in cfg.branches.items()}
    cache = str(out / "cache")
    views = list(cfg.tracks.views or cfg.data.cameras)
    data_over = {"data.data": cfg.data.out_dir, "data.tracks": str(cfg.tracks_dir), "data.views": views}
    tok_cfg = _load_stage(
        TrainTokenizerConfig, cfg.tokenizer, {**data_over, "out_dir": str(out / "tokenizer")}, "tokenizer"
    )
    fwd_over = {
        **data_over,
        "out_dir": str(out / "forward"),
        "tokenizer": str(out / "tokenizer" / "model"),
        "cache_dir": cache,
    }
    fwd_cfg = _load_stage(TrainForwardConfig, cfg.forward, fwd_over, "forward")
    reg_over = {**data_over, "out_dir": str(out / "regressor"), "cache_dir": cache}
    reg_cfg = _load_stage(TrainRegressorConfig, cfg.regressor, reg_over, "regressor")
    return _StageConfigs(branches, branch_cfgs, tok_cfg, fwd_cfg, reg_cfg, views, cache)


def _data_and_tracks(cfg: MainConfig, stages: StageLog, out: Path) -> tuple[dict, dict, str]:
    """Stages 1-3: demonstrations, tracks from every tracker, the tracker report and its GIF.
    Returns the generation summary, the tracker report and the key of the tracks."""
    from amplify_wm.commands.viz_tracks import VizTracksConfig, visualize_tracks
    from amplify_wm.data.metaworld import MetaWorldReader
    from amplify_wm.sim.record import generate_dataset
    from amplify_wm.tracks.preprocess import run_tracks
    from amplify_wm.tracks.scoring import tracker_report

    data_key = stable_hash({"data": stable_config(cfg.data, ("workers",)), "version": MAIN_JOB_VERSION})
    # 1. Demonstrations (generation also skips finished task files on its own).
    gen = stages.run("data", data_key, lambda: generate_dataset(cfg.data), (cfg.data.out_dir,))
    # 2. Tracks from every tracker.
    roots = {}
    for name in cfg.trackers:
        tcfg = dataclasses.replace(
            cfg.tracks, tracker=name, data=cfg.data.out_dir, out_dir=str(Path(cfg.tracks.out_dir) / name)
        )
        stages.run(
            f"tracks_{name}",
            stable_hash([data_key, stable_config(tcfg, ("workers",))]),
            lambda t=tcfg: (run_tracks(t), str(t.out_dir))[1],
            (tcfg.out_dir,),
        )
        roots[name] = tcfg.out_dir
    tracks_key = stable_hash([data_key, stable_config(cfg.tracks, ("workers", "tracker", "out_dir"))])

    # 3. Tracker report against the sim ground truth, and a GIF.
    def tracker_stage() -> dict:
        reader = MetaWorldReader(cfg.data.out_dir, views=cfg.tracks.views)
        rep = tracker_report(
            reader, roots["sim"], {k: v for k, v in roots.items() if k != "sim"}, image_size=tuple(cfg.data.image_size)
        )
        rep["generation"] = {k: gen[k] for k in ("expert_success_rate", "episodes_recorded", "seconds")}
        atomic_write_text(out / "tracker_report.json", json.dumps(rep, indent=2))
        gif = visualize_tracks(
            VizTracksConfig(
                data=cfg.data.out_dir,
                tracks=list(roots.values()),
                labels=list(roots),
                out=str(out / "tracks.gif"),
                hide_static=cfg.hide_static,
            )
        )
        return {**rep, "gif": str(gif)}

    trackers = stages.run(
        "tracker_report",
        stable_hash([tracks_key, cfg.trackers, cfg.hide_static]),
        tracker_stage,
        (out / "tracker_report.json", out / "tracks.gif"),
    )
    return gen, trackers, tracks_key


def _train_stage(stages: StageLog, name: str, kind: str, cfg, key: str, train_fn) -> str:
    """A model stage trained once (skipped when complete); its model directory."""
    model_dir = str(Path(cfg.out_dir) / "model")
    stages.run(f"train_{name}", key, lambda: str(train_once(kind, cfg, key, train_fn)[0]), (model_dir,))
    return model_dir


def _world_model(
    stages: StageLog, sc: _StageConfigs, tracks_key: str, out: Path, side_by_side: bool
) -> tuple[dict, dict, dict]:
    """Stages 4-5: the tokenizer and its held-out reconstruction; the forward model and the regression
    baseline, plans scored against both and zero motion. Returns their evaluations and model dirs."""
    from amplify_wm.commands.forward import EvalForwardConfig, eval_forward, train_forward, train_regressor
    from amplify_wm.commands.tokenizer import EvalTokenizerConfig, eval_tokenizer, train_tokenizer

    tok_key = stable_hash({"stage": "tokenizer", "config": stable_config(sc.tokenizer), "tracks": tracks_key})
    tok_dir = _train_stage(stages, "tokenizer", "tokenizer", sc.tokenizer, tok_key, train_tokenizer)
    tok_fp = fingerprint(tok_dir)
    tok_json = out / "tokenizer" / "eval_tokenizer_val.json"
    tok_eval = stages.run(
        "eval_tokenizer",
        tok_fp,
        lambda: eval_tokenizer(EvalTokenizerConfig(checkpoint=tok_dir, out=str(tok_json))),
        (tok_json,),
    )

    fwd_key = stable_hash(
        {"stage": "forward", "config": stable_config(sc.forward), "tokenizer": tok_fp, "tracks": tracks_key}
    )
    reg_key = stable_hash({"stage": "regressor", "config": stable_config(sc.regressor), "tracks": tracks_key})
    fwd_dir, reg_dir = (str(Path(c.out_dir) / "model") for c in (sc.forward, sc.regressor))
    # Both at once, one process and one thread each, when ``side_by_side``: on 2 cores that beats one
    # after the other on two threads (benchmarks/bench_side_by_side.py). Each skips or resumes on its own key.
    jobs = [("forward", sc.forward, fwd_key, train_forward), ("regressor", sc.regressor, reg_key, train_regressor)]
    stages.run(
        "train_forward_regressor",
        stable_hash([fwd_key, reg_key]),
        lambda: train_side_by_side(jobs, side_by_side),
        (fwd_dir, reg_dir),
    )
    fwd_json = out / "forward" / "eval_forward_val.json"
    fwd_eval = stages.run(
        "eval_forward",
        stable_hash([fingerprint(fwd_dir), fingerprint(reg_dir)]),
        lambda: eval_forward(
            EvalForwardConfig(checkpoint=fwd_dir, baseline=reg_dir, cache_dir=sc.cache, out=str(fwd_json))
        ),
        (fwd_json,),
    )
    return tok_eval, fwd_eval, {"tokenizer": tok_dir, "forward": fwd_dir, "regressor": reg_dir}


def run_main(cfg: MainConfig) -> dict:
    # Rendering (MuJoCo through Mesa's EGL) loads libLLVM; torch importing triton afterwards (at
    # the first optimizer) then segfaults. Importing torch's compiler stack first avoids it.
    import torch._dynamo  # noqa: F401

    t_start = time.perf_counter()
    out = Path(cfg.out_dir)
    # 0. Everything checked before anything runs: the branches asked for exist, every stage config loads.
    sc = _stage_configs(cfg, out)
    stages = StageLog(out / "main_job.json")
    save_config(cfg, out / "main_config.yaml")
    gen, trackers, tracks_key = _data_and_tracks(cfg, stages, out)  # 1-3
    tok_eval, fwd_eval, dirs = _world_model(stages, sc, tracks_key, out, cfg.side_by_side)  # 4-5

    # 6. The branches, each on the same data and world model.
    ctx = MainContext(
        out_dir=out,
        data_dir=cfg.data.out_dir,
        tracks_dir=str(cfg.tracks_dir),
        views=sc.views,
        tokenizer=dirs["tokenizer"],
        forward=dirs["forward"],
        regressor=dirs["regressor"],
        cache_dir=sc.cache,
        data_key=tracks_key,
        run_stage=stages.run,
    )
    branch_sections = []
    for name, branch_cfg in sc.branch_cfgs.items():
        log.info("main job: the %s branch", name)
        branch_sections += sc.branches[name].main_job(branch_cfg, ctx)

    # 7. The report (and the stage record, with what this run skipped).
    stages.save()
    sections = main_report.world_model_sections(gen, trackers, tok_eval, fwd_eval, out)
    report = main_report.write(cfg, out, sections + branch_sections, stages, time.perf_counter() - t_start)
    print(f"\nreport: {report['html']}\n(Markdown twin: {report['markdown']})", flush=True)
    return {
        "report": report["html"],
        "markdown": report["markdown"],
        "stages": str(stages.path),
        "ran": stages.ran,
        "seconds": round(time.perf_counter() - t_start, 1),
    }
