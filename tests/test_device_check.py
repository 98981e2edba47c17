"""The prepared GPU check (scripts/device_check.sh) end to end at its --smoke size on the CPU: every
section runs and is recorded with finite numbers, and a section that raises is recorded as an
error while the others still run."""

from __future__ import annotations

import importlib.util
import json
import logging
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "device_check.py"
SECTIONS = ["policy_latency", "kv_sampling", "train_presets", "tokenizer_auc"]
STAGES = ["tokenizer", "forward", "inverse", "video"]
TRAIN_KEYS = {"steps", "samples_per_s", "loss_start", "loss_end", "loss_curve", "loss_fell", "parameters", "ran_with"}


def leaves(tree, path="$"):
    """Every (path, value) at the leaves of a JSON tree."""
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield from leaves(v, f"{path}.{k}")
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            yield from leaves(v, f"{path}[{i}]")
    else:
        yield path, tree


def non_finite(tree) -> list:
    """Numbers that are not finite, and the strings the check writes for them ("nan", "inf", "-inf")."""
    return [
        (p, v)
        for p, v in leaves(tree)
        if v in ("nan", "inf", "-inf") or (isinstance(v, float) and not math.isfinite(v))
    ]


@pytest.fixture
def restore_loggers():
    """main() quiets the project's loggers, as a script does; other tests must find them as they were."""
    names = ("device_check", "accelerate", "amplify_wm", "policy", "video_diffusion")
    levels = {n: logging.getLogger(n).level for n in names}
    yield
    for n, level in levels.items():
        logging.getLogger(n).setLevel(level)


def load_module(monkeypatch):
    """scripts/device_check.py as a module (scripts/ is not a package); registered while the test runs."""
    spec = importlib.util.spec_from_file_location("device_check", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "device_check", module)  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def test_smoke_run_records_every_section_with_finite_numbers(tmp_path):
    out = tmp_path / "check.json"
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHON": sys.executable}
    proc = subprocess.run(
        ["bash", str(ROOT / "scripts" / "device_check.sh"), "--smoke", "--device", "cpu", "--out", str(out)],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    rec = json.loads(out.read_text())
    # 1. The run: finished, every section in order, no error, the machine and dtypes named.
    assert rec["finished"] and rec["errors"] == [] and rec["mode"] == "smoke"
    assert rec["order"] == SECTIONS and list(rec["sections"]) == SECTIONS
    assert {s: v["status"] for s, v in rec["sections"].items()} == {s: "ok" for s in SECTIONS}
    assert rec["device"]["type"] == "cpu" and rec["training_dtype"] == "fp32" and rec["torch"]
    assert "none" in rec["weights"]["vision_weights"] and rec["wall_s"] > 0
    assert not non_finite(rec), non_finite(rec)
    # 2. Each section's figures.
    s = rec["sections"]
    assert s["policy_latency"]["step_ms"]["median"] > 0 and s["policy_latency"]["hz_median"] > 0
    assert s["policy_latency"]["actions_finite"]
    kv = s["kv_sampling"]
    # KV-cached plans equal recomputed ones; the speed-up is a GPU figure, only measured here.
    assert kv["same_plans"] and kv["plan_ms_kv_cache"] > 0 and kv["speedup_kv_over_full"] > 0
    stages = s["train_presets"]["stages"]
    assert list(stages) == STAGES
    for name, st in stages.items():
        assert st["status"] == "ok", (name, st.get("error"))
        assert TRAIN_KEYS <= set(st), (name, TRAIN_KEYS - set(st))
        assert st["steps"] == 3 and st["ran_with"]["mixed_precision"] == "no" and st["parameters"]["total"] > 0
        assert [step for step, _ in st["loss_curve"]] == [1, 2, 3]
        assert st["loss_fell"], (name, st["loss_curve"])  # the seeded 3 steps learn, for every stage
    auc = s["tokenizer_auc"]
    for who in ("tokenizer", "zero_motion"):
        assert 0 <= auc["moving_points"][who]["delta_auc"] <= 1
        assert set(auc["all_points"][who]) == {"mse", "pixel_accuracy", "delta_auc"}
    assert 0 < auc["moving_points"]["share"] < 1  # the blobs move, the background does not
    assert auc["moving_delta_auc_gain"] == pytest.approx(
        auc["moving_points"]["tokenizer"]["delta_auc"] - auc["moving_points"]["zero_motion"]["delta_auc"]
    )


def test_a_section_that_raises_is_recorded_and_the_others_still_run(tmp_path, monkeypatch, restore_loggers):
    module = load_module(monkeypatch)

    def boom(check):
        raise RuntimeError("injected failure")

    monkeypatch.setitem(module.SECTIONS, "policy_latency", boom)
    out = tmp_path / "check.json"
    for var, value in (("CUDA_VISIBLE_DEVICES", ""), ("HF_HUB_OFFLINE", "1"), ("TRANSFORMERS_OFFLINE", "1")):
        monkeypatch.setenv(var, value)  # main() sets them for --device cpu; monkeypatch restores them after
    status = module.main(
        ["--smoke", "--device", "cpu", "--out", str(out), "--sections", "policy_latency", "kv_sampling"]
    )
    rec = json.loads(out.read_text())
    assert status == 1 and rec["finished"] and rec["errors"] == ["policy_latency"]
    failed = rec["sections"]["policy_latency"]
    assert failed["status"] == "error" and failed["error"] == "RuntimeError: injected failure"
    assert "injected failure" in failed["traceback"] and failed["seconds"] >= 0
    assert rec["sections"]["kv_sampling"]["status"] == "ok" and rec["sections"]["kv_sampling"]["same_plans"]


def test_a_stage_out_of_gpu_memory_starts_again_with_half_the_micro_batch(tmp_path, monkeypatch, restore_loggers):
    import torch

    module = load_module(monkeypatch)
    real, calls = module.fit_budgeted, []

    def first_call_runs_out(check, stage, max_steps, budget_s, out_dir, micro=None):
        calls.append(micro)
        if len(calls) == 1:
            raise torch.cuda.OutOfMemoryError("CUDA out of memory. Tried to allocate 2.00 GiB")
        return real(check, stage, max_steps, budget_s, out_dir, micro)

    monkeypatch.setattr(module, "fit_budgeted", first_call_runs_out)
    for var, value in (("CUDA_VISIBLE_DEVICES", ""), ("HF_HUB_OFFLINE", "1"), ("TRANSFORMERS_OFFLINE", "1")):
        monkeypatch.setenv(var, value)
    out = tmp_path / "check.json"
    assert (
        module.main(
            ["--smoke", "--device", "cpu", "--out", str(out), "--sections", "train_presets", "--stages", "tokenizer"]
        )
        == 0
    )
    stage = json.loads(out.read_text())["sections"]["train_presets"]["stages"]["tokenizer"]
    assert calls == [None, (8, 2)]  # the tiny preset's 16 x 1 (--smoke), then the same total batch in halves
    assert stage["status"] == "ok" and stage["steps"] == 3
    assert stage["out_of_memory_at"] == [
        {"batch_size": 16, "grad_accum": 1, "error": "CUDA out of memory. Tried to allocate 2.00 GiB"}
    ]
