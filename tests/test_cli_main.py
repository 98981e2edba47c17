"""End-to-end: the main job (`amplify-wm run`) on tiny data trains and evaluates every stage,
writes the report, skips what is complete on a second run and redoes only what a changed config
touches; the viz command draws a chosen demo; `train_once` skips, resumes and retrains."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import imageio.v3 as iio
import pytest
from conftest import skip_or_fail_under_ci

from amplify_wm.cli import main
from amplify_wm.training.runs import STAGE_JSON, stage_complete, train_once

STEPS = {"train.steps": 2, "train.batch_size": 8, "train.eval_every": 2, "train.save_every": 2, "train.progress": False}


def _main_args(root: Path, data: Path, tracks: Path) -> list[str]:
    """The main job on 2 button-press demos (1 trains, 1 is held out), every stage trained 2 steps,
    a closed-loop check of 1 task x 2 seeds x 40 simulator steps."""
    policy = {
        "experiment": "configs/experiments/main.yaml",
        "overrides": {
            "runs": [
                {
                    "name": "amplify",
                    "method": "AMPLIFY",
                    "x": "1 demo",
                    "forward": "main",
                    "inverse": "configs/inverse/tiny.yaml",
                    "overrides": {**STEPS, "finetune_steps": 1},
                },
                {
                    "name": "bc",
                    "method": "BC",
                    "x": "1 demo",
                    "inverse": "configs/inverse/tiny.yaml",
                    "overrides": {
                        **STEPS,
                        "model.use_codes": False,
                        "tokenizer": None,
                        "forward": None,
                        "finetune_steps": 0,
                    },
                },
            ],
            "eval_overrides": {"tasks": ["button-press"], "seeds": 2, "max_env_steps": 40, "progress": False},
        },
    }
    video = {
        "overrides": {**STEPS, "train.batch_size": 2, "train.eval_batches": 1, "train.num_workers": 0},
        "eval": {"seeds": 1, "max_clips": 2},
    }
    stage = json.dumps({"config": "{}", "overrides": STEPS})
    return [
        "run",
        "--out_dir",
        str(root),
        "--data.out_dir",
        str(data),
        "--data.tasks",
        "[button-press]",
        "--data.episodes",
        "2",
        "--data.workers",
        "1",
        "--tracks.data",
        str(data),
        "--tracks.out_dir",
        str(tracks),
        "--tracks.workers",
        "1",
        "--tokenizer",
        stage.replace("{}", "configs/tokenizer/tiny.yaml"),
        "--forward",
        stage.replace("{}", "configs/forward/tiny.yaml"),
        "--regressor",
        stage.replace("{}", "configs/regressor/tiny.yaml"),
        "--branches",
        json.dumps({"policy": policy, "video": video}),
    ]


def _fresh_clone_script():
    """scripts/experiments/main_job_fresh_clone.py as a module (scripts/ is not a package)."""
    spec = importlib.util.spec_from_file_location(
        "main_job_fresh_clone", Path(__file__).parents[1] / "scripts" / "experiments" / "main_job_fresh_clone.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_main_job_end_to_end(tmp_path, capsys):
    root = tmp_path / "run"
    data = root / "data"
    args = _main_args(root, data, root / "tracks")
    assert main(args) == 0, capsys.readouterr().err

    # 1. Every stage ran and left its output.
    stages = json.loads((root / "main_job.json").read_text())["stages"]
    assert list(stages) == [
        "data",
        "tracks_sim",
        "tracks_opencv",
        "tracker_report",
        "train_tokenizer",
        "eval_tokenizer",
        "train_forward_regressor",
        "eval_forward",
        "policy",
        "train_video",
        "eval_video",
    ]
    assert all(not s["skipped"] and s["seconds"] >= 0 and s["peak_rss_mb"]["self"] > 0 for s in stages.values())
    report = json.loads((root / "tracker_report.json").read_text())
    assert set(report["metrics"]) == {"opencv", "zero_motion"} == set(report["metrics_moving_points"])
    # Zero motion is right on the static background, not on the points that move.
    assert (
        report["metrics_moving_points"]["zero_motion"]["pixel_accuracy"]
        < report["metrics"]["zero_motion"]["pixel_accuracy"]
    )
    assert 0 < report["moving_fraction"] < 1
    for m in report["metrics"].values():
        assert 0 <= m["pixel_accuracy"] <= 1 and 0 <= m["delta_auc"] <= 1 and m["mse"] >= 0
    frames = iio.imread(root / "tracks.gif", index=None)
    assert frames.shape[0] > 5 and frames.shape[2] > 2 * 128 * 3  # two panels at scale 3
    for model in ("tokenizer", "forward", "regressor", "video/motion", "video/text_only"):
        assert stage_complete(root / model, json.loads((root / model / STAGE_JSON).read_text())["key"])
    policy = json.loads((root / "policy" / "results.json").read_text())
    assert [r["kind"] for r in policy["runs"]] == ["amplify", "bc"] and policy["expert"]["episodes"] == 2
    video = json.loads((root / "video" / "eval_video_val.json").read_text())
    assert {"text_only", "predicted_tokens", "true_tokens"} <= set(video) and video[
        "clips"
    ] == 1  # 1 held-out episode x 1 camera
    assert {"real", "copy_first_frame", "text_only", "true_tokens"} <= set(video["adherence"])

    # 2. The report: one self-contained page with every section, and its Markdown twin.
    html = (root / "report" / "report.html").read_text()
    for title in (
        "What ran",
        "Demonstrations and keypoint tracks",
        "Motion tokenizer",
        "Forward model",
        "Policy: AMPLIFY vs behaviour cloning",
        "Video: motion-conditioned vs text-only",
        "Configs",
        "Versions",
        "tiny models trained for minutes",
    ):
        assert title in html, title
    assert html.count("data:image/gif;base64,") >= 4 and 'src="http' not in html
    md = (root / "report" / "report.md").read_text()
    assert all((root / "report" / link).is_file() for link in _md_links(md)) and _md_links(md)
    assert str(root / "report" / "report.html") in capsys.readouterr().out  # where it is, printed

    # The fresh-clone benchmark reads what this report measured, and tables it.
    fresh = _fresh_clone_script()
    numbers = fresh.report_numbers(root)
    fwd = json.loads((root / "forward" / "eval_forward_val.json").read_text())["moving_points"]
    # The tiny tokenizer decodes by expected displacement; the paper's argmax stands beside it.
    assert numbers["decode"] == "expected_moving" and "amplify_argmax" in numbers["forward_moving"]
    tok = json.loads((root / "tokenizer" / "eval_tokenizer_val.json").read_text())
    assert "reconstruction_argmax" in tok["moving_points"] and "argmax decoding: the paper" in html
    assert numbers["forward_minus_regression_delta_auc"] == pytest.approx(
        fwd["amplify"]["delta_auc"] - fwd["regression"]["delta_auc"]
    )
    fwd_all = json.loads((root / "forward" / "eval_forward_val.json").read_text())
    # Per held-out episode; paired (and stated in the report) only over two or more of them.
    assert sum(e["moving_steps"] for e in fwd_all["per_episode"]) > 0
    assert ("paired_moving" in fwd_all) == (len(fwd_all["per_episode"]) >= 2) == ("AMPLIFY minus regression" in html)
    assert set(numbers["policy_success"]) == {"amplify", "bc", "expert"} and "true_tokens" in numbers["video"]
    record = {"commit": "0" * 40, "wall_with_setup_s": 1000.0, "setup_s": 100.0, "within_limit": True}
    record.update(peak_rss_mb_largest_process=2048, stages={"stage_seconds_total": 900.0}, **numbers)
    (tmp_path / "run1.json").write_text(json.dumps(record))
    (tmp_path / "run2.json").write_text(json.dumps({**record, "within_limit": False}))
    text = fresh.table([tmp_path / "run1.json", tmp_path / "run2.json"])
    assert "| 1 | 0000000 | 16 min 40 s | 100 s | 900 s | 2.00 GB |" in text
    assert "Within 18 min with set-up: 1 of 2;" in text

    # 3. A second run redoes nothing; changing the forward model's seed redoes what reads it.
    assert main(args) == 0
    stages = json.loads((root / "main_job.json").read_text())["stages"]
    assert all(s["skipped"] for s in stages.values())
    changed = [
        a
        if a != args[args.index("--forward") + 1]
        else a.replace('"train.progress"', '"train.seed": 7, "train.progress"')
        for a in args
    ]
    regressor_trained = (root / "regressor" / STAGE_JSON).stat().st_mtime_ns
    assert main(changed) == 0
    stages = json.loads((root / "main_job.json").read_text())["stages"]
    assert sorted(k for k, s in stages.items() if not s["skipped"]) == [
        "eval_forward",
        "eval_video",
        "policy",
        "train_forward_regressor",
    ]
    assert (root / "forward.previous" / STAGE_JSON).is_file()  # the old run moved aside, not deleted
    assert (root / "regressor" / STAGE_JSON).stat().st_mtime_ns == regressor_trained  # not retrained
    assert not (root / "regressor.previous").exists()

    # 4. The viz command on the same data, static points hidden, as MP4.
    out = root / "one.mp4"
    code = main(
        [
            "viz",
            "tracks",
            "--data",
            str(data),
            "--tracks",
            f"[{root / 'tracks' / 'sim'}]",
            "--out",
            str(out),
            "--hide_static",
            "true",
        ]
    )
    assert code == 0 and out.stat().st_size > 0

    # 5. Every image of the report loads in a real browser (skipped where there is none).
    from amplify_wm.report import BrowserUnavailable, check_report_in_browser

    try:
        check = check_report_in_browser(root / "report" / "report.html")
    except BrowserUnavailable as err:
        skip_or_fail_under_ci(f"no headless browser here: {err}")
    assert check["failures"] == [] and check["images"] == check["images_ok"] >= 8


def _md_links(md: str) -> list[str]:
    import re

    return re.findall(r"\]\((report_files/[^)]+)\)", md)


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--branches", '{"robots": {}}'], r"no installed branch is called \['robots'\]"),
        (
            ["--tokenizer.overrides", '{"out_dir": "elsewhere"}'],
            r"tokenizer.overrides sets \['out_dir'\], which the main job sets",
        ),
        (["--branches", '{"policy": {"experimnt": "x.yaml"}}'], r"branches.policy.experimnt"),
    ],
)
def test_main_job_refuses_bad_config_before_writing(tmp_path, capsys, extra, message):
    import re

    root = tmp_path / "run"
    code = main(
        [
            "run",
            "--out_dir",
            str(root),
            "--data.out_dir",
            str(root / "data"),
            "--data.tasks",
            "[button-press]",
            "--data.episodes",
            "1",
            "--tracks.out_dir",
            str(root / "tracks"),
            *extra,
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and re.search(message, err), err
    assert not (root / "data").exists() and not (root / "main_job.json").exists()


# ---------------------------------------------------------------------- train_once
def _stage_cfg(out: Path):
    import dataclasses

    @dataclasses.dataclass
    class Train:
        resume: bool = False

    @dataclasses.dataclass
    class Stage:
        out_dir: str = str(out)
        train: Train = dataclasses.field(default_factory=Train)

    return Stage()


def _fake_train(calls: list):
    def run(cfg):
        calls.append(cfg.train.resume)
        model = Path(cfg.out_dir) / "model"
        model.mkdir(parents=True, exist_ok=True)
        (model / "config.json").write_text(json.dumps({"model_type": "x", "config": {"n": len(calls)}}))
        (model / "model.safetensors").write_bytes(b"w" * len(calls))

    return run


def test_train_once_skips_resumes_and_retrains(tmp_path, monkeypatch):
    import amplify_wm.pretrained as pretrained  # fingerprint() reads the model config there

    monkeypatch.setattr(pretrained, "read_model_config", lambda d: json.loads((Path(d) / "config.json").read_text()))
    out = tmp_path / "stage"
    cfg, calls = _stage_cfg(out), []
    _, trained = train_once("x", cfg, "k1", _fake_train(calls))
    assert trained and calls == [False] and stage_complete(out, "k1")
    assert train_once("x", cfg, "k1", _fake_train(calls)) == (out / "model", False) and calls == [False]
    # Interrupted (marker incomplete, checkpoints there): the same key resumes in place.
    marker = json.loads((out / STAGE_JSON).read_text())
    (out / STAGE_JSON).write_text(json.dumps({**marker, "complete": False}))
    (out / "checkpoints").mkdir()
    train_once("x", cfg, "k1", _fake_train(calls))
    assert calls == [False, True] and stage_complete(out, "k1")
    # Another key: the old folder is moved aside and the stage trains from scratch.
    train_once("x", cfg, "k2", _fake_train(calls))
    assert calls == [False, True, False] and stage_complete(out, "k2") and not stage_complete(out, "k1")
    assert json.loads((tmp_path / "stage.previous" / STAGE_JSON).read_text())["key"] == "k1"
