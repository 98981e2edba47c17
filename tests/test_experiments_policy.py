"""``amplify-wm experiment policy``: a tiny experiment end to end (train, bundle, evaluate, table,
plot), skipped when complete, resumed after an interruption; bad experiment configs refused."""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

sys.path.insert(0, str(Path(__file__).parent))  # the tiny stages helper beside this file

from policy_stages import make_tokenizer  # noqa: E402

from amplify_wm.cli import main  # noqa: E402
from amplify_wm.config import ConfigError, load_config  # noqa: E402
from amplify_wm.data.reader import DataError  # noqa: E402
from amplify_wm.pretrained import CheckpointError  # noqa: E402
from policy.experiments import run as experiment_run  # noqa: E402
from policy.experiments.config import ExperimentConfig  # noqa: E402
from policy.experiments.plan import plan_experiment  # noqa: E402
from policy.experiments.run import run_experiment  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "configs/experiments/tiny.yaml"
TRAIN = {
    "train.batch_size": 8,
    "train.num_workers": 0,
    "train.tracker": "none",
    "train.progress": False,
    "train.warmup_steps": 1,
    "train.save_every": 1,
    "train.log_every": 1,
    "train.steps": 2,
}
SMALL = {"model.hidden": 16, "model.layers": 1, "model.heads": 2}


def _overrides(mw_data, mw_tracks, tmp_path, **kw) -> dict:
    """The tiny preset on the session fixtures: 2 tasks x 1 demo, tiny models, 2 steps, 1 short episode."""
    tok = tmp_path / "tok"
    if not tok.exists():
        make_tokenizer(tok)
    return {
        "tokenizer": str(tok),
        "data": {"data": str(mw_data), "tracks": str(mw_tracks), "views": ["corner"], "val_fraction": 0.0},
        "forward_overrides": {
            **TRAIN,
            **SMALL,
            "model.cond.vision_arch": "cnn",
            "model.cond.vision_frozen": False,
            "model.cond.vision_width": 16,
        },
        "inverse_overrides": {
            **TRAIN,
            **SMALL,
            "data.episodes_per_task": 1,
            "model.vision.vision_width": 16,
            "model.chunk_size": 4,
        },
        "eval_overrides": {
            "tasks": ["button-press"],
            "seeds": 1,
            "max_env_steps": 8,
            "num_workers": 0,
            "video": False,
            "progress": False,
        },
        "stages_dir": str(tmp_path / "stages"),
        "cache_dir": str(tmp_path / "cache"),
        "out_dir": str(tmp_path / "exp"),
        **kw,
    }


class Killed(Exception):
    """Stands for the run being killed (KeyboardInterrupt would stop pytest itself)."""


class Calls:
    """Counts (and optionally interrupts) the stage functions the experiment calls."""

    def __init__(self, monkeypatch, interrupt_bc_training: bool = False):
        self.inverse, self.forward, self.evals = [], [], []
        from amplify_wm.commands.forward import train_forward as real_fwd
        from policy.evaluate import evaluate_policy as real_eval
        from policy.train import train_inverse as real_inv

        def inverse(cfg):
            self.inverse.append((cfg.model.use_codes, cfg.train.resume))
            out = real_inv(cfg)
            if interrupt_bc_training and not cfg.model.use_codes:
                raise Killed  # killed after training, before the experiment recorded the stage
            return out

        def forward(cfg):
            self.forward.append(cfg.train.resume)
            return real_fwd(cfg)

        def evaluate(cfg):
            self.evals.append(Path(cfg.out_dir).name)
            return real_eval(cfg)

        monkeypatch.setattr(experiment_run, "train_inverse", inverse)
        monkeypatch.setattr(experiment_run, "train_forward", forward)
        monkeypatch.setattr(experiment_run, "evaluate_policy", evaluate)


def test_tiny_experiment_end_to_end_skips_when_complete_and_resumes(mw_data, mw_tracks, tmp_path, monkeypatch):
    cfg = load_config(ExperimentConfig, TINY, _overrides(mw_data, mw_tracks, tmp_path))
    out = tmp_path / "exp"
    # 1. Interrupted while the second run (BC) trains: the first run is recorded, nothing tabulated.
    calls = Calls(monkeypatch, interrupt_bc_training=True)
    with pytest.raises(Killed):
        run_experiment(cfg)
    assert calls.forward == [False] and calls.inverse == [(True, False), (False, False)]
    assert calls.evals == ["amplify_k1"]
    assert (out / "runs/amplify_k1.json").is_file() and not (out / "runs/bc_k1.json").exists()
    assert not (out / "results.md").exists()
    # 2. Run again: the finished stages are skipped, the interrupted BC stage is resumed (not restarted),
    #    then BC and the expert are evaluated and everything tabulated.
    calls = Calls(monkeypatch)
    first = run_experiment(cfg)
    assert calls.forward == [] and calls.inverse == [(False, True)]
    assert calls.evals == ["bc_k1", "expert"]
    assert first["runs"]["amplify_k1"]["reused"] and not first["runs"]["bc_k1"]["reused"]
    results = json.loads((out / "results.json").read_text())
    assert [r["name"] for r in results["runs"]] == ["amplify_k1", "bc_k1"]
    assert [r["kind"] for r in results["runs"]] == ["amplify", "bc"]
    assert results["tasks"] == ["button-press"] and results["expert"]["kind"] == "expert"
    for row in results["runs"] + [results["expert"]]:
        assert row["episodes"] == 1 and 0.0 <= row["mean_success"] <= 1.0
        # The row is the evaluation's own result, on the same seeds for every row.
        ev = json.loads(Path(row["eval_results"]).read_text())
        assert ev["mean_success"] == row["mean_success"] and ev["seed_base"] == 9 and ev["seeds_per_camera"] == 1
        assert ev["max_env_steps"] == 8
    bundle = json.loads((Path(results["runs"][0]["bundle"]) / "bundle.json").read_text())
    assert bundle["kind"] == "amplify" and bundle["frame_stride"] == 4
    table = (out / "results.md").read_text()
    assert "| run | method | demos per task | button-press | mean ± s.e. | episodes |" in table
    for name in ("amplify_k1", "bc_k1", "expert"):
        assert f"| {name} |" in table
    assert (out / "results.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # 3. Unchanged config: every run skipped, nothing trained or evaluated, the same numbers.
    calls = Calls(monkeypatch)
    again = run_experiment(cfg)
    assert calls.inverse == calls.forward == calls.evals == []
    assert all(r["reused"] for r in again["runs"].values())
    assert again["runs"] == {k: {**v, "reused": True} for k, v in first["runs"].items()}
    # 4. Another evaluation config (long enough for the expert to press the button): every row
    #    evaluated again, no stage retrained; the table shows what the evaluation measured.
    cfg2 = load_config(
        ExperimentConfig,
        TINY,
        _overrides(
            mw_data,
            mw_tracks,
            tmp_path,
            eval_overrides={**_overrides(mw_data, mw_tracks, tmp_path)["eval_overrides"], "max_env_steps": 160},
        ),
    )
    calls = Calls(monkeypatch)
    run_experiment(cfg2)
    assert calls.inverse == calls.forward == [] and calls.evals == ["amplify_k1", "bc_k1", "expert"]
    assert json.loads((out / "eval/bc_k1/results.json").read_text())["max_env_steps"] == 160
    results = json.loads((out / "results.json").read_text())
    assert results["expert"]["mean_success"] == 1.0 and results["eval"]["max_env_steps"] == 160
    assert "| expert | scripted expert |  | 100.0 | 100.0 ± 0.0 | 1 |" in (out / "results.md").read_text()


def test_an_experiment_split_over_processes_by_only_gives_the_whole_table(mw_data, mw_tracks, tmp_path, monkeypatch):
    """``only`` splits one experiment over processes writing into one out_dir: each trains and
    evaluates its own runs, tabulates the others' records where they exist, and the last run
    without ``only`` reuses everything. A name that is neither a run, a method nor the expert is
    refused before anything trains."""

    def cfg(**kw):
        return load_config(ExperimentConfig, TINY, _overrides(mw_data, mw_tracks, tmp_path, **kw))

    out = tmp_path / "exp"
    calls = Calls(monkeypatch)
    run_experiment(cfg(only=["BC", "expert"]))
    assert calls.inverse == [(False, False)] and calls.evals == ["bc_k1", "expert"] and calls.forward == []
    results = json.loads((out / "results.json").read_text())
    assert [r["name"] for r in results["runs"]] == ["bc_k1"] and results["expert"]["name"] == "expert"
    calls = Calls(monkeypatch)
    run_experiment(cfg(only=["amplify_k1"]))
    assert calls.inverse == [(True, False)] and calls.evals == ["amplify_k1"]
    results = json.loads((out / "results.json").read_text())
    assert [r["name"] for r in results["runs"]] == ["amplify_k1", "bc_k1"]  # the preset's order, BC's record reused
    assert results["expert"]["reused"]
    calls = Calls(monkeypatch)
    whole = run_experiment(cfg())
    assert calls.inverse == calls.forward == calls.evals == []
    assert all(r["reused"] for r in whole["runs"].values()) and set(whole["runs"]) == {"amplify_k1", "bc_k1", "expert"}
    with pytest.raises(ValueError, match=r"only: \['bc'\]; each must be a run's name or method"):
        cfg(only=["bc"])


def test_only_the_other_runs_start_while_an_existing_forward_model_is_not_there_yet(mw_data, mw_tracks, tmp_path):
    """A forward model given by path that does not exist yet (still training elsewhere) leaves out the
    runs that use it when ``only`` does not select them, so BC starts beside it; the same config
    with its AMPLIFY run selected, or without ``only``, is refused with the path in the error.
    The BC run's key is the one the whole experiment gives it, so its record is the same."""
    later = tmp_path / "forward_later"
    runs = [
        {"name": "amplify", "method": "AMPLIFY", "forward": "later", "inverse": "configs/inverse/tiny.yaml"},
        {"name": "bc", "method": "BC", "inverse": "configs/inverse/experiments_bc.yaml"},
    ]
    forwards = [{"name": "later", "path": str(later)}]
    plans, _, eval_key = _plan(mw_data, mw_tracks, tmp_path, runs=runs, forwards=forwards, only=["BC", "expert"])
    assert [p.spec.name for p in plans] == ["bc"]
    for only in (["amplify"], None):
        with pytest.raises(CheckpointError, match=f"checkpoint not found: {later}"):
            _plan(mw_data, mw_tracks, tmp_path, runs=runs, forwards=forwards, only=only)
    # Once it is there, every run is planned, and BC's key is unchanged.
    fwd = [{"name": "later", "config": "configs/forward/tiny.yaml"}]
    whole, _, whole_key = _plan(mw_data, mw_tracks, tmp_path, runs=runs, forwards=fwd)
    assert [p.spec.name for p in whole] == ["amplify", "bc"] and whole_key == eval_key
    assert whole[1].key == plans[0].key and whole[1].inverse_key == plans[0].inverse_key


SPLIT_RUNS = [  # an AMPLIFY run and a BC run, for the split tests
    {"name": "amplify", "forward": "videos_1", "inverse": "configs/inverse/tiny.yaml"},
    {"name": "bc", "inverse": "configs/inverse/experiments_bc.yaml"},
]
SPLIT = {"train_tasks": ["button-press"], "held_out_tasks": ["door-open"]}  # zero-shot: door-open held out


def _plan(mw_data, mw_tracks, tmp_path, **kw):
    return plan_experiment(load_config(ExperimentConfig, TINY, _overrides(mw_data, mw_tracks, tmp_path, **kw)))


def test_bad_experiment_configs_are_refused_before_anything_trains(mw_data, mw_tracks, tmp_path, capsys):
    runs = SPLIT_RUNS
    # The split reaches the inverse models' data and the evaluation.
    plans, ev, _ = _plan(mw_data, mw_tracks, tmp_path, runs=runs, eval_overrides=None, split=SPLIT)
    assert [p.inverse.data.tasks for p in plans] == [["button-press"], ["button-press"]]
    assert ev.tasks == ["door-open"] and str(mw_data) in ev.training_data
    assert plans[1].kind == "bc" and plans[1].forward is None
    # A typo in the experiment file, through the command line: one line, exit status 2.
    bad = tmp_path / "typo.yaml"
    bad.write_text(yaml.safe_dump({**yaml.safe_load(TINY.read_text()), "runz": []}))
    assert main(["experiment", "policy", "--config", str(bad)]) == 2
    assert "unknown config key 'runz' (did you mean 'runs'?)" in capsys.readouterr().err
    # A typo in a run's overrides names the run and the key.
    typo = [{**runs[0], "overrides": {"data.episodes_per_tsk": 1}}]
    with pytest.raises(ConfigError, match=r"run 'amplify': unknown config key 'data.episodes_per_tsk'"):
        _plan(mw_data, mw_tracks, tmp_path, runs=typo)
    # Unknown tasks in the split, or tasks the data does not hold; a zero-shot split whose held-out
    # tasks are training tasks; a split that holds out every task (nothing for the inverse models).
    bad_splits = [
        (DataError, r"unknown Meta-World task\(s\) \['open-the-fridge'\]", ["button-press"], ["open-the-fridge"]),
        (DataError, r"holds no demos of task\(s\) \['drawer-open'\]", ["button-press", "drawer-open"], ["door-open"]),
        (
            ConfigError,
            r"held-out task\(s\) \['door-open'\] are also training tasks",
            ["button-press", "door-open"],
            ["door-open"],
        ),
        (
            ConfigError,
            r"split holds out every task \(\['button-press', 'door-open'\]\)",
            [],
            ["button-press", "door-open"],
        ),
    ]
    for error, match, train_tasks, held_out_tasks in bad_splits:
        with pytest.raises(error, match=match):
            split = {"train_tasks": train_tasks, "held_out_tasks": held_out_tasks}
            _plan(mw_data, mw_tracks, tmp_path, eval_overrides=None, split=split)
    # The split decides the evaluated tasks: a second say in eval_overrides is refused.
    with pytest.raises(ConfigError, match="eval_overrides.tasks conflicts with split"):
        _plan(mw_data, mw_tracks, tmp_path, split=SPLIT)
    # BC with a forward model, AMPLIFY without one, a forward model nobody defined.
    with pytest.raises(ConfigError, match="behaviour cloning .* set forward null"):
        _plan(mw_data, mw_tracks, tmp_path, runs=[{**runs[1], "forward": "videos_1"}])
    with pytest.raises(ConfigError, match="reads motion codes .* name a forward model"):
        _plan(mw_data, mw_tracks, tmp_path, runs=[{**runs[0], "forward": None}])
    with pytest.raises(ConfigError, match="forward 'nowhere' is not in forwards"):
        _plan(mw_data, mw_tracks, tmp_path, runs=[{**runs[0], "forward": "nowhere"}])
    with pytest.raises(ConfigError, match="duplicate name"):
        _plan(mw_data, mw_tracks, tmp_path, runs=[runs[0], runs[0]])
    assert not (tmp_path / "exp").exists() and not (tmp_path / "stages").exists()  # nothing written


def test_a_split_never_gives_the_inverse_models_a_held_out_tasks_actions(mw_data, mw_tracks, tmp_path):
    """Asserted on the data the inverse stages load (``make_inverse_inputs``, both splits): only the
    training task's windows, and no action of a held-out demo; the forward model keeps every video."""
    from amplify_wm.data.metaworld import MetaWorldReader
    from policy.inverse import InverseConfig, InverseDynamics
    from policy.train import make_inverse_inputs

    plans, ev, _ = _plan(mw_data, mw_tracks, tmp_path, runs=SPLIT_RUNS, eval_overrides=None, split=SPLIT)
    reader = MetaWorldReader(mw_data)
    held_out = [reader.low_dim(r)["actions"] for r in reader.refs() if r.task == "door-open"]
    assert held_out and ev.tasks == ["door-open"]
    for plan in plans:
        model = InverseDynamics(
            InverseConfig(
                use_codes=False,
                vision=dataclasses.replace(plan.inverse.model.vision, vision_frozen=False),
                chunk_size=4,
            )
        )
        for split in ("train", "all"):  # "all": every episode the stage's reader gives
            inputs = make_inverse_inputs(model, plan.inverse.data, split, None, str(tmp_path / "cache"))
            windows = inputs.windows
            assert {windows.task(i) for i in range(len(windows))} == {"button-press"}, (plan.spec.name, split)
            for seen in windows.actions:
                assert not any(seen.shape == a.shape and np.allclose(seen, a) for a in held_out)
    assert plans[0].forward.train.data.tasks is None  # the forward model: the videos of every task


def test_runs_of_a_curve_train_on_nested_subsets_of_the_splits_training_tasks(mw_data, mw_tracks, tmp_path):
    """``train_tasks: n`` = the first n of split.train_tasks (the zero-shot curve over the number of
    training tasks); a count the split cannot give is refused in one line before anything trains."""
    bc = {"inverse": "configs/inverse/experiments_bc.yaml"}
    split = {"train_tasks": ["button-press", "door-open"], "held_out_tasks": ["drawer-open"]}
    runs = [
        {"name": "bc_1", "x": "1", "train_tasks": 1, **bc},
        {"name": "bc_2", "x": "2", "train_tasks": 2, **bc},
        {"name": "bc_all", **bc},
    ]
    plans, ev, _ = _plan(mw_data, mw_tracks, tmp_path, runs=runs, eval_overrides=None, split=split)
    assert [p.inverse.data.tasks for p in plans] == [
        ["button-press"],
        ["button-press", "door-open"],
        ["button-press", "door-open"],
    ]
    assert plans[1].inverse_key == plans[2].inverse_key  # all of them = the split's list: the same stage
    assert plans[0].inverse_key != plans[1].inverse_key and ev.tasks == ["drawer-open"]
    for bad, match in (
        (3, r"run 'bc_1': train_tasks \(3\) exceeds the split's 2 training tasks"),
        (0, r"run 'bc_1': train_tasks must be >= 1"),
    ):
        with pytest.raises(ConfigError, match=match):
            _plan(
                mw_data, mw_tracks, tmp_path, runs=[{**runs[0], "train_tasks": bad}], eval_overrides=None, split=split
            )
    with pytest.raises(
        ConfigError, match=r"train_tasks \(1\) counts split.train_tasks, but the experiment has no split"
    ):
        _plan(mw_data, mw_tracks, tmp_path, runs=runs[:1])
    # A run's own data.tasks must be the tasks its count gives.
    with pytest.raises(ConfigError, match=r"conflicts with the split's training tasks \['button-press'\]"):
        _plan(
            mw_data,
            mw_tracks,
            tmp_path,
            runs=[{**runs[0], "overrides": {"data.tasks": ["door-open"]}}],
            eval_overrides=None,
            split=split,
        )
    assert not (tmp_path / "exp").exists() and not (tmp_path / "stages").exists()  # nothing written


def test_the_presets_mirror_the_papers_splits():
    cfgs = {
        n: load_config(ExperimentConfig, ROOT / f"configs/experiments/{n}.yaml")
        for n in ("in_distribution", "few_shot", "zero_shot", "video_scaling")
    }
    for name, cfg in cfgs.items():
        assert cfg.eval == "configs/eval/avdc.yaml" and cfg.expert, name
        assert cfg.tokenizer == "runs/tokenizer/experiments", name
        assert {r.method for r in cfg.runs} >= {"AMPLIFY"}, name
    few = cfgs["few_shot"]
    assert sorted({r.overrides["data.episodes_per_task"] for r in few.runs}) == [2, 5, 10]
    assert {r.forward for r in few.runs if r.forward} == {"all_videos"}
    split = cfgs["zero_shot"].split
    from amplify_wm.sim.metaworld_env import AVDC_TASKS

    assert sorted(split.train_tasks + split.held_out_tasks) == sorted(AVDC_TASKS) and len(split.held_out_tasks) == 3
    vs = cfgs["video_scaling"]
    assert [r.x for r in vs.runs] == ["0", "2", "5", "10", "all"]
    assert vs.inverse_overrides == {"data.episodes_per_task": 2}
    assert vs.runs[0].forward is None  # 0 videos = behaviour cloning on the 2 demos


def test_the_replication_and_many_task_presets_are_what_they_say():
    """The replication presets: 3 training seeds per method and condition, seed 0 the single-run preset's
    own run; the many-task split covers the 50 v3 tasks with nested subsets; the full protocol."""
    from amplify_wm.sim.metaworld_env import available_tasks

    def load(name):
        return load_config(ExperimentConfig, ROOT / f"configs/experiments/{name}.yaml")

    single = {r.name: r for r in load("in_distribution_cpu").runs}
    for name, conditions in (
        ("in_distribution_cpu_seeds", ["all demos"]),
        ("few_shot_cpu_seeds", ["2"]),
        ("few_shot_k5_cpu_seeds", ["5"]),
    ):
        cfg = load(name)
        for method in ("AMPLIFY", "BC"):
            for x in conditions:
                runs = [r for r in cfg.runs if r.method == method and r.x == x]
                assert sorted(r.overrides["train.seed"] for r in runs) == [0, 1, 2], (name, method, x)
                # the runs differ in their seed only
                assert len({json.dumps({k: v for k, v in r.overrides.items() if k != "train.seed"}) for r in runs}) == 1
    for r in load("in_distribution_cpu_seeds").runs:
        if r.overrides["train.seed"] == 0:  # the same stage as in_distribution_cpu.yaml's run
            base = single["amplify" if r.method == "AMPLIFY" else "bc"]
            assert {k: v for k, v in r.overrides.items() if k != "train.seed"} == base.overrides
            assert r.inverse == base.inverse
    many = load("zero_shot_many_cpu")
    split = many.split
    # every v3 task but bin-picking, whose expert fell short of 20 demos (docs/RESULTS.md)
    assert sorted(split.train_tasks + split.held_out_tasks) == [t for t in available_tasks() if t != "bin-picking"]
    assert len(split.held_out_tasks) == 10 and many.data["data"] == "data/metaworld_all"
    for method in ("AMPLIFY", "BC"):
        counts = [r.train_tasks or len(split.train_tasks) for r in many.runs if r.method == method]
        assert counts == [5, 10, 20, 39]
        assert [r.x for r in many.runs if r.method == method] == [str(c) for c in counts]
    # Play data: the same split, forward model and evaluation; the play dataset holds the training
    # tasks only; the demo-trained rows are zero_shot_many's own runs (the same stages).
    from amplify_wm.sim.record import MetaWorldDataConfig

    play = load("zero_shot_play_cpu")
    assert play.split == split and play.stages_dir == many.stages_dir and play.forwards == many.forwards
    data = load_config(MetaWorldDataConfig, ROOT / "configs/data/metaworld_play.yaml")
    assert data.tasks == split.train_tasks and data.action_noise > 0 and data.keep_failed
    on_play = [r for r in play.runs if r.x == "play"]
    assert {r.method for r in on_play} == {"AMPLIFY", "BC"}
    assert all(r.overrides["data.data"] == data.out_dir for r in on_play)
    by_name = {r.name: r for r in many.runs}
    for r in play.runs:
        if r.x == "demos":
            assert (r.inverse, r.forward, r.overrides, r.train_tasks) == (
                by_name[r.name].inverse,
                by_name[r.name].forward,
                by_name[r.name].overrides,
                by_name[r.name].train_tasks,
            )
    full = load("in_distribution_cpu_825")
    assert "seeds" not in (full.eval_overrides or {}) and full.eval == "configs/eval/avdc.yaml"
    assert [r.overrides for r in full.runs] == [single["amplify"].overrides, single["bc"].overrides]


def test_task_columns_drop_what_every_task_name_shares():
    from policy.experiments.table import short_task_names

    lo = [f"libero_object/pick_up_the_{o}_and_place_it_in_the_basket" for o in ("milk", "bbq_sauce", "butter")]
    assert short_task_names(lo) == ["milk", "bbq_sauce", "butter"]
    assert short_task_names(["door-open", "door-close"]) == ["door-open", "door-close"]  # nothing shared by words
    assert short_task_names(["a_x", "a_x_y"]) == ["x", "x_y"] and short_task_names(["suite/only_one"]) == ["only_one"]


def test_a_table_with_only_the_expert_recorded_yet_is_written(tmp_path):
    """`--only '["expert"]'` run before any policy's record exists: its table and plot hold the
    expert alone (this once stopped the process after the expert's evaluation was recorded)."""
    from policy.experiments.plot import plot_results
    from policy.experiments.table import results_table

    expert = {
        "name": "expert",
        "method": "scripted expert",
        "x": "",
        "kind": "expert",
        "mean_success": 1.0,
        "mean_stderr": 0.0,
        "episodes": 6,
        "tasks": {t: {"success_rate": 1.0} for t in ("a", "b")},
    }
    results = {
        "name": "zs",
        "description": "",
        "x_label": "inverse-training tasks",
        "tasks": ["a", "b"],
        "split": {"train_tasks": ["c"], "held_out_tasks": ["a", "b"]},
        "eval": {"cameras": ["corner"], "seeds": 3, "seed_base": 9, "max_env_steps": 500},
        "runs": [],
        "expert": expert,
    }
    assert plot_results(results, tmp_path / "r.png").stat().st_size > 0
    assert "| expert | scripted expert |  | 100.0 | 100.0 | 100.0 ± 0.0 | 6 |" in results_table(results)


def test_runs_of_one_condition_are_summarised_by_their_mean_and_spread(tmp_path):
    """Training-seed replicates (several runs with the same method and x): each keeps its row, a
    'mean of n runs' row gives their mean and standard deviation, and the plot draws one bar."""
    from policy.experiments.plot import plot_results
    from policy.experiments.table import method_differences, results_table

    def run(name, method, x, rates):
        tasks = {t: {"success_rate": p} for t, p in zip(("a", "b"), rates)}
        return {
            "name": name,
            "method": method,
            "x": x,
            "tasks": tasks,
            "mean_success": sum(rates) / 2,
            "mean_stderr": 0.05,
            "episodes": 6,
        }

    results = {
        "name": "seeds",
        "description": "",
        "x_label": "demos",
        "tasks": ["a", "b"],
        "split": None,
        "eval": {"cameras": ["corner"], "seeds": 3, "seed_base": 9, "max_env_steps": 500},
        "runs": [
            run("amp_s0", "AMPLIFY", "2", [1.0, 0.0]),
            run("amp_s1", "AMPLIFY", "2", [1.0, 0.5]),
            run("bc_s0", "BC", "2", [0.0, 0.5]),
        ],
        "expert": None,
    }
    table = results_table(results)
    assert "| amp_s0 | AMPLIFY | 2 | 100.0 | 0.0 | 50.0 ± 5.0 | 6 |" in table
    # mean of 0.50 and 0.75 = 62.5, sample s.d. 17.7; per task 100.0 and 25.0; 12 episodes
    assert "| *mean of 2 runs* | AMPLIFY | 2 | 100.0 | 25.0 | 62.5 ± 17.7 (s.d. over runs) | 12 |" in table
    assert "mean of 1 runs" not in table and table.count("mean of") == 1
    assert "Differences over training seeds" not in table  # BC has one run: no spread to compare with
    assert plot_results(results, tmp_path / "r.png").stat().st_size > 0
    # Numeric conditions (a curve over the number of training tasks) make one line per method.
    import matplotlib.pyplot as plt

    curve = {**results, "runs": [run(f"{m}_{n}", m, str(n), [n / 40, 0.0]) for m in ("AMPLIFY", "BC") for n in (5, 40)]}
    drawn = []
    real_close = plt.close
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(plt, "close", lambda fig: drawn.append(fig) or real_close(fig))
        plot_results(curve, tmp_path / "curve.png")
    (ax,) = drawn[0].axes
    assert ax.get_xscale() == "log" and [t.get_text() for t in ax.get_xticklabels()] == ["5", "40"]
    lines = [ln for ln in ax.get_lines() if ln.get_marker() == "o"]
    assert [list(ln.get_xdata()) for ln in lines] == [[5.0, 40.0], [5.0, 40.0]]
    assert list(lines[0].get_ydata()) == pytest.approx([100 * 5 / 80, 50.0])  # AMPLIFY's means, in %
    # A second BC seed: AMPLIFY 0.625 (s.d. 0.177) against BC 0.25 and 0.50 = 0.375 (s.d. 0.177).
    results["runs"].append(run("bc_s1", "BC", "2", [0.5, 0.5]))
    (d,) = method_differences(results["runs"])
    assert d["a"] == "AMPLIFY" and d["b"] == "BC" and d["runs_a"] == d["runs_b"] == 2
    assert d["difference"] == pytest.approx(0.25) and d["ratio"] == pytest.approx(0.625 / 0.375)
    assert d["sd_a"] == pytest.approx(0.125 * 2**0.5) and d["sd_b"] == pytest.approx(0.125 * 2**0.5)
    # Pooled 0.5, 0.75 | 0.25, 0.5: of the 6 splits into two pairs, 4 differ by 0.25 (the observed
    # difference) and 2 by 0; the ties make 4/6 also the smallest p these values allow.
    assert d["p"] == pytest.approx(4 / 6) and d["p_floor"] == pytest.approx(4 / 6)
    assert "| 2 | AMPLIFY − BC | +25.0 | 1.67× | 17.7 / 17.7 | 2 / 2 | 0.67 (0.67) |" in results_table(results)
    # Distinct values, AMPLIFY 0.5, 0.75 against BC 0.0, 0.25: every split but the observed one and
    # its mirror differs less, so p = 2/6, the floor of 2 seeds against 2.
    results["runs"][-2:] = [run("bc_s0", "BC", "2", [0.0, 0.0]), run("bc_s1", "BC", "2", [0.25, 0.25])]
    (d,) = method_differences(results["runs"])
    assert d["difference"] == pytest.approx(0.5) and d["p"] == pytest.approx(1 / 3) == d["p_floor"]
