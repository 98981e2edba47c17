"""The scripts that carry an experiment's results across sessions: a RESULTS table back into
results.json form (scripts/experiments/results_from_table.py) and several sessions' points joined into
one curve (scripts/experiments/zero_shot_curve_figure.py)."""

import importlib.util
import json
import math
from pathlib import Path

import pytest

from policy.experiments.table import results_table

SCRIPTS = Path(__file__).parents[1] / "scripts" / "experiments"


def _load(name):
    spec = importlib.util.spec_from_file_location(name, SCRIPTS / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _row(name, method, x, rates, n=4):
    tasks = {t: {"success_rate": p, "stderr": math.sqrt(p * (1 - p) / n), "episodes": n} for t, p in rates.items()}
    err = math.sqrt(sum(v["stderr"] ** 2 for v in tasks.values())) / len(rates)
    return {
        "name": name,
        "method": method,
        "x": x,
        "tasks": tasks,
        "mean_success": sum(rates.values()) / len(rates),
        "mean_stderr": err,
        "episodes": n * len(rates),
    }


def _results(runs, expert=None, seeds=2):
    tasks = ["door-close", "faucet-open"]
    return {
        "version": 1,
        "name": "curve",
        "description": "A curve.",
        "x_label": "inverse-training tasks",
        "tasks": tasks,
        "split": {"train_tasks": ["reach", "push", "hammer"], "held_out_tasks": tasks},
        "eval": {"seeds": seeds, "seed_base": 9, "cameras": ["corner", "corner2"], "max_env_steps": 500},
        "runs": runs,
        "expert": expert,
    }


def test_a_results_table_reads_back_into_the_numbers_it_was_written_from(tmp_path):
    mod = _load("results_from_table")
    runs = [
        _row("amplify_2", "AMPLIFY", "2", {"door-close": 0.5, "faucet-open": 0.25}),
        _row("bc_2", "BC", "2", {"door-close": 0.0, "faucet-open": 0.25}),
    ]
    for r in runs:
        r["train_tasks"] = ["reach", "push"]
    expert = {**_row("expert", "scripted expert", "", {"door-close": 1.0, "faucet-open": 0.75}), "kind": "expert"}
    results = _results(runs, expert)
    table = results_table(results).split("\n", 1)[1]  # as RESULTS quotes it: without its "# name" title
    doc = f"# Results\n\n### The curve\n\nSome text.\n\n{table}\n### Next\n\n| a | b |\n|---|---|\n"
    back = mod.transcribe(doc, "### The curve", {**results, "runs": []}, "RESULTS, 'The curve'")
    assert [r["name"] for r in back["runs"]] == ["amplify_2", "bc_2"] and back["expert"]["name"] == "expert"
    for got, want in zip(back["runs"] + [back["expert"]], runs + [expert]):
        assert got["mean_success"] == pytest.approx(want["mean_success"], abs=5e-4)
        assert got["mean_stderr"] == pytest.approx(want["mean_stderr"], abs=5e-4)
        for t in results["tasks"]:
            assert got["tasks"][t]["success_rate"] == pytest.approx(want["tasks"][t]["success_rate"], abs=5e-4)
            assert got["tasks"][t]["episodes"] == 4
    assert back["runs"][0]["train_tasks"] == ["reach", "push"] and "Transcribed from" in back["description"]
    # A mean that disagrees with its own cells is refused, not carried over.
    bad = doc.replace("| 37.5 ±", "| 40.0 ±")
    assert bad != doc
    with pytest.raises(SystemExit, match="disagrees with its cells"):
        mod.transcribe(bad, "### The curve", results, "x")
    with pytest.raises(SystemExit, match="no heading"):
        mod.transcribe(doc, "### Missing", results, "x")


def test_points_of_one_experiment_join_and_others_are_refused(tmp_path):
    mod = _load("zero_shot_curve_figure")
    first = _results(
        [
            _row("amplify_2", "AMPLIFY", "2", {"door-close": 0.5, "faucet-open": 0.0}),
            _row("bc_3", "BC", "3", {"door-close": 0.0, "faucet-open": 0.0}),
        ]
    )
    second = _results(
        [
            _row("amplify_3", "AMPLIFY", "3", {"door-close": 0.75, "faucet-open": 0.5}),
            _row("bc_3", "BC", "3", {"door-close": 0.25, "faucet-open": 0.0}),
        ]
    )
    files = []
    for i, r in enumerate((first, second)):
        files.append(tmp_path / f"points_{i}.json")
        files[-1].write_text(json.dumps(r))
    joined = mod.join(files)
    assert [r["name"] for r in joined["runs"]] == ["amplify_2", "amplify_3", "bc_3"]
    assert joined["runs"][2]["mean_success"] == pytest.approx(0.125)  # the later file's bc_3
    other = tmp_path / "other.json"
    other.write_text(json.dumps(_results([], seeds=3)))  # other seeds: other episodes
    with pytest.raises(SystemExit, match="'eval' differs"):
        mod.join([files[0], other])


def test_the_diagnosis_reads_held_out_tasks_from_the_experiments_data_not_the_play_data():
    """Inverse models trained on play data (training tasks only): the held-out windows come from the
    experiment's data, and the training tasks are scored on both datasets' validation episodes."""
    from amplify_wm.data.dataset import DataConfig

    mod = _load("zero_shot_diagnosis")
    split = {"train_tasks": ["reach", "push"], "held_out_tasks": ["door-close"]}
    play = DataConfig(data="data/play", tracks="tracks/play", tasks=["reach", "push"])
    groups = mod.diagnosis_groups(play, split, {"data": "data/all", "tracks": "tracks/all"})
    assert list(groups) == ["held_out", "training", "training_demos"]
    held, how = groups["held_out"]
    assert (held.data, held.tracks, list(held.tasks), how) == ("data/all", "tracks/all", ["door-close"], "all")
    assert groups["training"] == (play, "val")
    demos, how = groups["training_demos"]
    assert (demos.data, demos.tracks, list(demos.tasks), how) == ("data/all", "tracks/all", ["reach", "push"], "val")
    # Trained on the experiment's own data (or none named): two groups, both from that data.
    same = DataConfig(data="data/all", tracks="tracks/all", tasks=["reach", "push"])
    for exp_data in ({"data": "data/all", "tracks": "tracks/all"}, None):
        groups = mod.diagnosis_groups(same, split, exp_data)
        assert list(groups) == ["held_out", "training"]
        assert groups["held_out"][0].data == "data/all" and list(groups["held_out"][0].tasks) == ["door-close"]


def _eval_dir(root, name, tasks):
    """An `eval policy` output folder: tasks/<task>.json with one record per start."""
    (root / name / "tasks").mkdir(parents=True)
    for task, outcomes in tasks.items():
        episodes = [
            {"camera": "agentview+eye_in_hand", "seed": s, "success": ok, "env_steps": 500}
            for s, ok in enumerate(outcomes)
        ]
        (root / name / "tasks" / f"{task.replace('/', '_')}.json").write_text(
            json.dumps({"task": task, "episodes": episodes})
        )
    return root / name


def test_paired_rollouts_count_the_starts_only_one_policy_solves_and_test_them_exactly(tmp_path, capsys):
    mod = _load("paired_rollouts")
    a = _eval_dir(tmp_path, "a", {"s/milk": [True, True, False, False], "s/butter": [True, False, True]})
    b = _eval_dir(tmp_path, "b", {"s/milk": [True, False, False, False], "s/butter": [False, False, False]})
    mod.main([str(a), str(b)])
    out = json.loads(capsys.readouterr().out)
    assert out["tasks"]["s/milk"] == {
        "starts": 4,
        "both": 1,
        "only_first": 1,
        "only_second": 0,
        "neither": 2,
        "first": 2,
        "second": 1,
        "sign_test_p": 1.0,
    }
    assert out["all"]["only_first"] == 3 and out["all"]["only_second"] == 0 and out["all"]["both"] == 1
    assert out["all"]["sign_test_p"] == pytest.approx(0.25)  # 3 of 3 discordant one way: 2 * (1/2)^3
    assert mod.sign_test(0, 5) == pytest.approx(2 / 32) and mod.sign_test(2, 4) == 1.0 and mod.sign_test(0, 0) == 1.0
    # different starts (another seed) are refused; --common drops a task only one has finished
    c = _eval_dir(tmp_path, "c", {"s/milk": [True, True, False, False, True]})
    with pytest.raises(SystemExit, match="not from the same starts"):
        mod.main([str(a), str(c)])
    d = _eval_dir(tmp_path, "d", {"s/milk": [False, False, True, False]})
    mod.main([str(a), str(d), "--common"])
    out = json.loads(capsys.readouterr().out)
    assert list(out["tasks"]) == ["s/milk"] and out["all"]["only_first"] == 2 and out["all"]["only_second"] == 1
    with pytest.raises(SystemExit, match="no tasks"):
        mod.main([str(tmp_path / "missing"), str(a)])


def test_plan_batch_invariance_decodes_in_chunks_and_counts_margins_and_flips():
    import torch
    from test_forward import batch as forward_batch
    from test_forward import tiny_forward

    mod = _load("plan_batch_invariance")
    model = tiny_forward()
    b = {k: v for k, v in forward_batch(6, 0).items() if k != "codes"}
    for size in (1, 4, 6):  # one at a time, 4 + 2, the whole batch: the same windows, in order
        want = torch.cat([model.generate({k: v[s : s + size] for k, v in b.items()}) for s in range(0, 6, size)])
        assert torch.equal(mod.plans_in_batches(model, b, size), want)
    whole = model.generate(b)
    margins = mod.greedy_margins(model, b, whole)
    assert margins.shape == whole.shape and margins.min() > -1e-4  # greedy: each code is (about) the argmax
    other = (whole + 1) % 1920
    assert (mod.greedy_margins(model, b, other)[:, 0] < 0).all()  # the first code sees the same context
    ref = torch.tensor([[1, 2], [3, 4], [5, 6]])
    diff = torch.tensor([[1, 2], [3, 9], [8, 8]])
    out = mod.compare({1: ref, 8: ref.clone(), 32: diff}, torch.tensor([[0.5, 2e-5], [1.0, 3.0], [5e-3, 1.0]]))
    assert out["plans_differing"] == {"8": 0, "32": 2} and out["codes_differing"] == {"8": 0, "32": 3}
    assert out["plans_with_a_margin_below"] == {"1e-05": 0, "0.0001": 1, "0.001": 1, "0.01": 2}
    assert out["steps_with_a_margin_below"]["0.01"] == 2 and out["median_smallest_margin"] == pytest.approx(5e-3)


def test_plan_streaks_counts_edge_steps_and_straight_runs_on_known_tracks():
    import torch

    edge_stats = _load("plan_streaks").edge_stats
    size, radius, t = (128, 128), 7, 17
    px = 2 / (size[0] - 1)  # one pixel in normalised units
    steps = torch.arange(t, dtype=torch.float32)
    down_at_edge = torch.stack([steps * 7 * px - 0.5, torch.zeros(t)], -1)  # 7 px down every step
    down_slow = torch.stack([steps * 3 * px - 0.5, torch.full((t,), 0.2)], -1)  # 3 px: straight, not at the edge
    still = torch.full((t, 2), 0.3)
    tracks = torch.stack([down_at_edge, down_slow, still], dim=1)[None, None]  # (1 1 t 3 2)
    moving = torch.tensor([[[True, True, False]]])
    out = edge_stats(tracks, size, radius, moving)
    assert out["all_points"]["edge_step_share"] == pytest.approx(1 / 3)
    assert out["all_points"]["vertical_edge_step_share"] == pytest.approx(1 / 3)
    assert out["moving_points"]["edge_streak_point_share"] == 0.5
    assert out["moving_points"]["straight_run_point_share"] == 1.0
    assert out["all_points"]["straight_run_point_share"] == pytest.approx(2 / 3)
