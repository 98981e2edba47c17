"""Aggregation over training seeds (amplify_wm/seeds.py), checked against numbers worked by hand."""

import pytest

from amplify_wm.seeds import exceeds_spread, over_seeds, paired_over_seeds


def test_mean_and_spread_over_seeds_as_by_hand():
    s = over_seeds([0.50, 0.40, 0.30])
    # mean 0.4; deviations 0.1, 0, -0.1 -> sum of squares 0.02 / (3 - 1) = 0.01 -> s.d. 0.1
    assert s["mean"] == pytest.approx(0.4) and s["sd"] == pytest.approx(0.1)
    assert (s["min"], s["max"], s["n"]) == (0.30, 0.50, 3)
    one = over_seeds([0.7])
    assert one["mean"] == 0.7 and one["sd"] is None and not exceeds_spread(one)


def test_paired_differences_and_the_verdict():
    # seeds 0, 1: AMPLIFY 24.1, 23.9 dB; text only 23.5, 23.6 -> differences 0.6, 0.3: mean 0.45, s.d. 0.2121
    d = paired_over_seeds([24.1, 23.9], [23.5, 23.6])
    assert d["values"] == pytest.approx([0.6, 0.3]) and d["mean"] == pytest.approx(0.45)
    assert d["sd"] == pytest.approx(0.3 / 2**0.5)
    assert exceeds_spread(d) and not exceeds_spread(d, target=0.5)  # above its spread, below the +0.5 dB goal
    assert not exceeds_spread(paired_over_seeds([1.0, 0.0], [0.0, 0.2]))  # mean 0.4 < s.d. 0.85
    with pytest.raises(ValueError, match="one value of each condition per seed"):
        paired_over_seeds([1.0], [1.0, 2.0])
    with pytest.raises(ValueError, match="NaN"):
        over_seeds([1.0, float("nan")])


def _script(name: str):
    """scripts/experiments/<name>.py as a module (scripts/ is not a package)."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(
        name, Path(__file__).parents[1] / "scripts" / "experiments" / f"{name}.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _video_seeds():
    return _script("video_seeds")


def test_the_video_seed_table_pairs_each_seeds_conditions():
    mod = _video_seeds()

    def run(copy, text, pred, true):
        row = lambda p: {"psnr": p, "ssim": 0.5, "lpips": None}  # noqa: E731
        return {
            "checkpoint": "x",
            "clips": 4,
            "sampler": "ddim",
            "steps": 10,
            "copy_first_frame": row(copy),
            "text_only": row(text),
            "predicted_tokens": row(pred),
            "true_tokens": row(true),
        }

    agg = mod.aggregate([run(20.0, 21.5, 22.1, 22.4), run(20.0, 21.0, 21.8, 21.9)])
    assert agg["conditions"]["text_only"]["psnr"]["mean"] == pytest.approx(21.25)
    assert "lpips" not in agg["conditions"]["text_only"] and "shuffled_tokens" not in agg["conditions"]
    gain = agg["differences"]["+ predicted - text only"]  # 0.6 and 0.8: mean 0.7, s.d. 0.141
    assert gain["values"] == pytest.approx([0.6, 0.8]) and gain["met"] is True
    assert agg["differences"]["text only - copy"]["met"] is True  # 1.5 and 1.0: mean 1.25 >= 1, s.d. 0.35
    assert agg["differences"]["+ true - + predicted"]["values"] == pytest.approx([0.3, 0.1])
    assert "| + predicted - text only | +0.60 | +0.80 | 0.70 ± 0.14 |" in mod.table(agg)
    assert agg["per_task"] == {}  # these JSONs have no per-task rows: the table leaves the section out


def test_the_video_seed_table_breaks_the_gain_down_per_task_and_says_where_its_sign_holds():
    mod = _video_seeds()

    def run(per_task):  # per_task: task -> (text, predicted, true) PSNR
        def row(i):
            return {
                "psnr": 0.0,
                "ssim": 0.5,
                "lpips": None,
                "per_task": {t: {"psnr": v[i], "n": 3} for t, v in per_task.items()},
            }

        return {
            "checkpoint": "x",
            "sampler": "ddim",
            "steps": 10,
            "copy_first_frame": {"psnr": 0.0, "ssim": 0.5},
            "text_only": row(0),
            "predicted_tokens": row(1),
            "true_tokens": row(2),
        }

    seed0 = run({"door-open": (20.0, 20.5, 20.7), "hammer": (22.0, 22.2, 21.9), "reach": (21.0, 21.0, 21.0)})
    seed1 = run({"door-open": (21.0, 21.3, 21.1), "hammer": (22.0, 21.6, 21.8)})  # "reach" is not in seed 1
    rows = mod.aggregate([seed0, seed1])["per_task"]
    assert sorted(rows) == ["door-open", "hammer"]
    assert rows["door-open"]["predicted - text only"]["values"] == pytest.approx([0.5, 0.3])
    assert rows["door-open"]["predicted - text only"]["same_sign_every_seed"] is True
    assert rows["hammer"]["predicted - text only"]["mean"] == pytest.approx(-0.1)  # +0.2 and -0.4
    assert rows["hammer"]["predicted - text only"]["same_sign_every_seed"] is False
    assert rows["hammer"]["true - text only"]["values"] == pytest.approx([-0.1, -0.2])
    assert rows["hammer"]["true - text only"]["same_sign_every_seed"] is True
    assert "| door-open (3/3) | +0.50 / +0.30 | +0.40 | yes |" in mod.table(mod.aggregate([seed0, seed1]))

    seed0["text_only"]["per_segment_psnr"] = {"0": 23.0, "1": 22.0, "2": 21.0}
    seed0["predicted_tokens"]["per_segment_psnr"] = {"0": 23.5, "1": 21.5, "2": 22.0}
    seed1["text_only"]["per_segment_psnr"] = {"0": 23.0, "1": 22.0}  # no third segment in seed 1's episodes
    seed1["predicted_tokens"]["per_segment_psnr"] = {"0": 23.1, "1": 22.3}
    segments = mod.aggregate([seed0, seed1])["per_segment"]
    assert list(segments) == ["0", "1"]
    assert segments["0"]["values"] == pytest.approx([0.5, 0.1]) and segments["1"]["mean"] == pytest.approx(-0.1)


def test_the_sampler_table_pairs_episodes_with_the_reference_and_reads_the_speed_only_when_timed_alike():
    mod = _script("video_samplers")

    def run(sampler, steps, eta, wall, text, per_sample=True):
        copy = [20.0, 21.0, 22.0]
        row = {"psnr": sum(text) / 3, "psnr_sem": 0.1, "ssim": 0.7, "sharpness": 0.8, "n": 3}
        if per_sample:
            row["psnr_per_sample"] = text
        gain = [t - c for t, c in zip(text, copy)]
        return {
            "checkpoint": "m",
            "episodes": 3,
            "sampler": sampler,
            "steps": steps,
            "eta": eta,
            "wall_s": wall,
            "copy_first_frame": {"psnr": 21.0, "n": 3, **({"psnr_per_sample": copy} if per_sample else {})},
            "text_only": row,
            "text_only_minus_copy_first_frame": {"psnr": sum(gain) / 3, "psnr_sem": 0.2},
        }

    ref = run("ddpm", 100, 0.0, 1000.0, [21.0, 22.0, 23.0])
    fast = run("ddim", 10, 0.0, 100.0, [20.5, 21.5, 22.8])  # -0.5, -0.5, -0.2 by episode: -0.4 paired
    slow_loss = run("ddim", 10, 1.0, 200.0, [20.0, 21.9, 23.0])  # 5x faster, -0.37 dB
    out = mod.compare(ref, [fast, slow_loss], same_conditions=True)
    f, s = out["samplers"]["ddim-10 η=0"], out["samplers"]["ddim-10 η=1"]
    assert f["minus_reference"]["paired"] and f["minus_reference"]["psnr"] == pytest.approx(-0.4)
    assert f["minus_reference"]["psnr_sem"] == pytest.approx(0.1)  # s.d. of (-0.5, -0.5, -0.2) / sqrt 3
    assert f["speedup"] == pytest.approx(10.0) and f["met"] is True
    assert s["within_loss"] is True and s["met"] is False  # within 0.5 dB but only 5x faster
    untimed = mod.compare(ref, [fast])  # not timed alike: no verdict, and the table prints no speed-up
    assert untimed["samplers"]["ddim-10 η=0"]["met"] is None and "| 10.0× |" not in mod.table(untimed)
    assert "| 10.0× | yes |" in mod.table(out)
    assert "| ddim-10 η=0 | 100 | 21.60 ± 0.10 | 0.700 | 0.80 |" in mod.table(out)
    # An older reference without per-episode scores: the difference of the means, said to be unpaired.
    old = mod.compare(run("ddpm", 100, 0.0, 1000.0, [21.0, 22.0, 23.0], per_sample=False), [fast])
    assert old["samplers"]["ddim-10 η=0"]["minus_reference"] == {
        "psnr": pytest.approx(-0.4),
        "psnr_sem": None,
        "paired": False,
    }
    mod._check_same_episodes(ref, fast, "fast")
    with pytest.raises(ValueError, match="episodes"):
        mod._check_same_episodes(
            ref, {**fast, "copy_first_frame": {"psnr": 21.0, "n": 3, "psnr_per_sample": [20, 21, 23]}}, "x"
        )
    with pytest.raises(ValueError, match="one model"):
        mod._check_same_episodes(ref, {**fast, "checkpoint": "other"}, "x")


def _testbed_eval(copy: list[float], text: list[float], true: list[float], auc_text: list, auc_true: list) -> dict:
    """The parts of an `eval video` JSON the testbed table reads: per-clip PSNR (SSIM alike) and ΔAUC."""

    def row(psnr):
        return {
            "psnr": sum(psnr) / len(psnr),
            "ssim": sum(psnr) / len(psnr) / 100,
            "psnr_per_sample": psnr,
            "ssim_per_sample": [p / 100 for p in psnr],
        }

    adh = {
        name: {"vs_true": {"delta_auc": sum(a for a in auc if a is not None) / 2, "delta_auc_per_clip": auc}}
        for name, auc in (("text_only", auc_text), ("true_tokens", auc_true))
    }
    return {
        "clips": len(copy),
        "sampler": "ddim",
        "steps": 10,
        "copy_first_frame": row(copy),
        "text_only": row(text),
        "true_tokens": row(true),
        "adherence": adh,
    }


def test_the_video_testbed_table_pairs_rows_by_clip_and_pools_seeds():
    mod = _script("video_testbed_table")
    # seed 0: true - text per clip = +1, +3 ; seed 1: +2, +2  -> pooled mean 2, s.d. 0.8165, s.e.m. 0.4082
    s0 = _testbed_eval([20, 21], [22, 22], [23, 25], [0.1, None], [0.3, 0.2])
    s1 = _testbed_eval([20, 21], [21, 23], [23, 25], [0.2, 0.2], [0.25, 0.3])
    out = mod.table([s0, s1])
    diff = out["minus_text_only"]["true_tokens"]
    assert diff["psnr"]["mean"] == pytest.approx(2.0) and diff["psnr"]["sem"] == pytest.approx((2 / 3) ** 0.5 / 2)
    assert diff["psnr"]["per_seed"] == pytest.approx([2.0, 2.0])
    # ΔAUC pairs skip the clip without moving points (None): 0.2, 0.05, 0.1
    assert diff["delta_auc_vs_true"]["mean"] == pytest.approx(0.35 / 3) and diff["delta_auc_vs_true"]["n"] == 3
    # Against other evaluations on the same clips: (23 - 22, 25 - 22) and (23 - 21, 25 - 23) of true tokens.
    others = [
        _testbed_eval([20, 21], [22, 22], [22, 22], [0, 0], [0.1, 0.1]),
        _testbed_eval([20, 21], [21, 23], [21, 23], [0, 0], [0.2, 0.2]),
    ]
    vs = mod.versus([s0, s1], others)["true_tokens"]
    assert vs["psnr"]["mean"] == pytest.approx(2.0) and vs["psnr"]["per_seed"] == pytest.approx([2.0, 2.0])
    assert vs["delta_auc_vs_true"]["mean"] == pytest.approx((0.2 + 0.1 + 0.05 + 0.1) / 4)
    with pytest.raises(SystemExit, match="not on the same clips"):
        mod.versus([s0], [_testbed_eval([20, 21], [22, 21], [0, 0], [0, 0], [0, 0])])
    with pytest.raises(SystemExit, match="one sampler per table"):
        mod.table([s0, {**s1, "sampler": "ddpm", "steps": 100}])


def test_the_premise_table_pairs_each_forward_models_plans_by_clip():
    mod = _script("video_premise_table")

    def with_pred(ev: dict, pred: list[float], auc: list, accuracy: float) -> dict:
        row = {
            "psnr": sum(pred) / len(pred),
            "ssim": 0.0,
            "n": len(pred),
            "psnr_per_sample": pred,
            "ssim_per_sample": [p / 100 for p in pred],
            "per_task": {"t": {"psnr": sum(pred) / len(pred)}},
        }
        adh = {**ev["adherence"], "predicted_tokens": {"vs_true": {"delta_auc": 0.5, "delta_auc_per_clip": auc}}}
        return {**ev, "predicted_tokens": row, "adherence": adh, "predicted_token_accuracy": accuracy}

    testbed = _testbed_eval([20, 21], [22, 22], [23, 25], [0.1, None], [0.3, 0.2])
    own = with_pred(testbed, [22, 23], [0.2, 0.1], 0.1)
    many = with_pred(testbed, [24, 24], [0.4, 0.3], 0.3)
    out = mod.table(testbed, {"own": own, "many": many}, {"many": many, "own": own})
    assert out["reproduces_testbed"]["paired_with_text_only"]
    t = out["testbed_clips"]
    # many - own per clip: +2, +1 -> 1.5 +- 0.5; many - text: +2, +2; ΔAUC skips the clip without text's
    assert t["predicted_by_many"]["minus_own"]["psnr"]["mean"] == pytest.approx(1.5)
    assert t["predicted_by_many"]["minus_own"]["psnr"]["sem"] == pytest.approx(0.5)
    assert t["predicted_by_many"]["minus_text_only"]["psnr"]["mean"] == pytest.approx(2.0)
    assert t["predicted_by_many"]["minus_text_only"]["delta_auc"]["n"] == 1
    assert t["predicted_by_own"]["minus_true_tokens"]["psnr"]["mean"] == pytest.approx(-1.5)
    assert out["unseen_tasks"]["predicted_by_own"]["minus_many"]["psnr"]["mean"] == pytest.approx(-1.5)
    # Another model (its true tokens' clips differ): never paired with the committed text-only row.
    moved = {**many, "true_tokens": {**many["true_tokens"], "psnr_per_sample": [23, 24]}}
    out = mod.table(testbed, {"many": moved}, {})
    assert not out["reproduces_testbed"]["paired_with_text_only"]
    assert "minus_text_only" not in out["testbed_clips"]["predicted_by_many"]


def test_the_batch_layout_table_names_the_starts_whose_outcome_differs(tmp_path):
    import json

    table = _script("libero_batch_layout_table").table

    def run(name, episodes):
        (tmp_path / name / "tasks").mkdir(parents=True)
        task = {"task": "libero_spatial/t0", "episodes": episodes}
        (tmp_path / name / "tasks" / "t0.json").write_text(json.dumps(task))
        return tmp_path / name

    a = run(
        "batch1",
        [{"seed": 0, "success": True, "success_step": 120}, {"seed": 1, "success": False, "success_step": None}],
    )
    b = run(
        "batch4",
        [{"seed": 0, "success": True, "success_step": 121}, {"seed": 1, "success": False, "success_step": None}],
    )
    out = table([a, b])
    assert out["starts"] == 2 and out["success_rate"] == {"batch1": 0.5, "batch4": 0.5}
    assert out["starts_whose_outcome_differs"] == ["libero_spatial/t0/init_0"]  # a step later is a different scene
    assert table([a, a])["starts_whose_outcome_differs"] == []


def test_wilson_pooled_and_stratified_errors_by_hand():
    from amplify_wm.seeds import pooled_stderr, stratified_stderr, wilson_interval

    lo, hi = wilson_interval(5, 10)
    assert abs(lo - 0.2366) < 1e-4 and abs(hi - 0.7634) < 1e-4
    assert wilson_interval(0, 10)[0] == 0.0 and abs(wilson_interval(10, 10)[1] - 1.0) < 1e-12
    # 13 of 30 successes all in one of three tasks: the pooled error is the larger one.
    assert abs(pooled_stderr(13, 30) - 0.0905) < 1e-3
    per_task = [(10, 10), (3, 10), (0, 10)]
    assert abs(stratified_stderr(per_task) - (0.3 * 0.7 / 10) ** 0.5 / 3) < 1e-12
    assert stratified_stderr(per_task) < pooled_stderr(13, 30)


def test_the_permutation_test_states_its_floor():
    from amplify_wm.seeds import bootstrap_interval, permutation_test

    three = permutation_test([4, 5, 6], [1, 2, 3])  # as far apart as 3 seeds against 3 can be
    assert three["p"] == three["floor"] == 0.1 and three["splits"] == 20 and three["difference"] == 3
    two = permutation_test([4, 5], [1, 2])
    assert abs(two["floor"] - 1 / 3) < 1e-12
    assert permutation_test([1, 3, 5], [2, 4, 6])["p"] > 0.5
    lo, hi = bootstrap_interval([1.0, 2.0, 3.0, 4.0])
    assert 1.0 <= lo < 2.5 < hi <= 4.0 and bootstrap_interval([1.0, 2.0, 3.0, 4.0]) == (lo, hi)


def test_the_paired_bootstrap_weights_units_and_keeps_them_whole():
    from amplify_wm.seeds import paired_bootstrap

    a, b, w = [0.8, 0.6, 0.7], [0.7, 0.7, 0.6], [1.0, 3.0, 1.0]
    r = paired_bootstrap(a, b, w)
    assert abs(r["difference"] - (0.1 - 0.3 + 0.1) / 5) < 1e-12  # weighted, as over the whole split
    assert (r["ahead"], r["behind"], r["units"]) == (2, 1, 3)
    lo, hi = r["interval"]
    assert lo < r["difference"] < hi and lo >= -0.1 - 1e-12 and hi <= 0.1 + 1e-12  # within the units' range
    assert paired_bootstrap(a, b, w) == r  # seeded
    same = paired_bootstrap([0.5, 0.9], [0.4, 0.8])  # every unit ahead by 0.1: no doubt at all
    assert same["interval"] == [pytest.approx(0.1), pytest.approx(0.1)] and same["ahead"] == 2
    for bad, match in (
        (([1.0], [0.0]), "at least two units"),
        (([1.0, 2.0], [0.0]), "one value of each condition per unit"),
        (([1.0, float("nan")], [0.0, 0.0]), "finite"),
        (([1.0, 2.0], [0.0, 0.0], [0.0, 0.0]), "not all 0"),
    ):
        with pytest.raises(ValueError, match=match):
            paired_bootstrap(*bad)
