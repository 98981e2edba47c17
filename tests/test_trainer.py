"""The generic trainer: schedule, checkpoints, exact resume, EMA, NaN handling, two processes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from amplify_wm.pretrained import CheckpointError, load_pretrained
from amplify_wm.training.trainer import (
    EpochSampler,
    TrainConfig,
    Trainer,
    latest_checkpoint,
    lr_factor,
    seed_everything,
)

sys.path.insert(0, str(Path(__file__).parent))
from tiny_model import (  # noqa: E402
    CACHE_SIZE,
    TWO_PROCESSES,
    VAL_SIZE,
    TinyConfig,
    TinyRegressor,
    ToyData,
    train_config,
)

TESTS = Path(__file__).parent


def _trainer(out, cfg, model_cfg=TinyConfig(), data=None):
    seed_everything(cfg.seed)
    model = TinyRegressor(model_cfg)
    return Trainer(
        model,
        data or ToyData(),
        ToyData(16, seed=1),
        cfg,
        out,
        run_config={"model": {"width": model_cfg.width, "dropout": model_cfg.dropout}},
    )


def _train_losses(out) -> dict[int, float]:
    lines = [json.loads(x) for x in (Path(out) / "train_log.jsonl").read_text().splitlines()]
    return {r["step"]: r["loss"] for r in lines if r["split"] == "train"}


def test_lr_schedule_warmup_then_cosine_to_floor():
    cfg = TrainConfig(steps=100, warmup_steps=10, min_lr_ratio=0.1)
    assert lr_factor(0, cfg) == pytest.approx(0.1)
    assert lr_factor(9, cfg) == pytest.approx(1.0)
    assert lr_factor(10, cfg) == pytest.approx(1.0)
    assert lr_factor(55, cfg) == pytest.approx(0.1 + 0.9 * 0.5)
    assert lr_factor(100, cfg) == pytest.approx(0.1)
    assert lr_factor(50, TrainConfig(steps=100, warmup_steps=10, schedule="constant")) == 1.0


def test_sampler_shards_are_disjoint_and_epochs_differ():
    shards = [list(EpochSampler(10, seed=3, rank=r, world=2)) for r in range(2)]
    assert len(shards[0]) == len(shards[1]) == 5 and not set(shards[0]) & set(shards[1])
    s = EpochSampler(10, seed=3)
    first = list(s)
    s.set_epoch(1)
    assert list(s) != first and sorted(list(s)) == list(range(10))
    s.set_epoch(0, start=4)
    assert list(s) == first[4:]


@pytest.mark.parametrize("ema", [False, True])
def test_resume_reproduces_the_uninterrupted_run(tmp_path, ema, monkeypatch):
    # 1. The uninterrupted run.
    full = _trainer(tmp_path / "full", train_config(ema=ema))
    full.fit()
    want = _train_losses(tmp_path / "full")
    assert sorted(want) == list(range(1, 9))
    # 2. The same run killed right after its step-4 checkpoint ...
    real_save = Trainer.save_checkpoint

    def save_then_die(self):
        path = real_save(self)
        if self.step == 4:
            raise KeyboardInterrupt("killed")
        return path

    monkeypatch.setattr(Trainer, "save_checkpoint", save_then_die)
    with pytest.raises(KeyboardInterrupt):
        _trainer(tmp_path / "cut", train_config(ema=ema)).fit()
    monkeypatch.setattr(Trainer, "save_checkpoint", real_save)
    assert latest_checkpoint(tmp_path / "cut").name == "step_000004"
    # ... and a half-written checkpoint left behind by a crash mid-save.
    (tmp_path / "cut/checkpoints/.step_000006.partial/state").mkdir(parents=True)
    # 3. Resumed: the same losses, bit for bit, and the same final weights.
    resumed = _trainer(tmp_path / "cut", train_config(ema=ema, resume=True))
    resumed.fit()
    got = _train_losses(tmp_path / "cut")
    assert got == want
    assert not (tmp_path / "cut/checkpoints/.step_000006.partial").exists()
    a = load_file(tmp_path / "full/model/model.safetensors")
    b = load_file(tmp_path / "cut/model/model.safetensors")
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_training_time_is_logged_and_carried_through_a_resume(tmp_path):
    _trainer(tmp_path, train_config(steps=4)).fit()
    saved = json.loads((tmp_path / "checkpoints/step_000004/trainer_state.json").read_text())
    assert saved["time_s"] > 0 and saved["cpu_s"] > 0
    resumed = _trainer(tmp_path, train_config(steps=8, resume=True))
    assert resumed.time_s == 0.0
    resumed.fit()
    lines = [json.loads(x) for x in (tmp_path / "train_log.jsonl").read_text().splitlines()]
    times = [r["time_s"] for r in lines if r["split"] == "train"]
    assert len(times) == 8 and times == sorted(times)  # cumulative, never reset by the resume
    assert resumed.time_s > saved["time_s"] and resumed.cpu_s > saved["cpu_s"]


class OneSecondSteps:
    """The trainer module's clock, on which every optimizer step takes exactly one second of ``time_s``:
    the trainer reads ``perf_counter`` once before and once after a step, and each read is one second on."""

    def __init__(self):
        self.now = 0.0
        self.process_time = time.process_time

    def perf_counter(self) -> float:
        self.now += 1.0
        return self.now


def test_a_time_limit_stops_early_saves_and_a_resume_goes_on(tmp_path, monkeypatch, caplog):
    import amplify_wm.training.trainer as trainer_module

    monkeypatch.setattr(trainer_module, "time", OneSecondSteps())
    with caplog.at_level("INFO", logger="amplify_wm.training.trainer"):
        out = _trainer(tmp_path, train_config(steps=8, time_limit_s=2.5)).fit()
    # 1. Step 3 is the one during which the limit is reached: the last, logged, evaluated and saved.
    assert out["step"] == 3 and "val/loss" in out
    assert sorted(_train_losses(tmp_path)) == [1, 2, 3]
    lines = [json.loads(x) for x in (tmp_path / "train_log.jsonl").read_text().splitlines()]
    assert [r["step"] for r in lines if r["split"] == "val"] == [3]
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == ["step_000003"]
    assert json.loads((tmp_path / "model/config.json").read_text())["step"] == 3
    assert "time_limit_s 2.5 reached after 3.0 s of training: stopping at step 3 of 8" in caplog.text
    # 2. The training time is carried through a resume: a limit of 5 s stops two steps later,
    # and without a limit the run goes on to its last step.
    assert _trainer(tmp_path, train_config(steps=8, time_limit_s=5, resume=True)).fit()["step"] == 5
    assert _trainer(tmp_path, train_config(steps=8, time_limit_s=5, resume=True)).fit()["step"] == 5  # nothing left
    assert _trainer(tmp_path, train_config(steps=8, resume=True)).fit()["step"] == 8
    assert sorted(_train_losses(tmp_path)) == list(range(1, 9))
    with pytest.raises(ValueError, match="time_limit_s must be > 0"):
        train_config(time_limit_s=0)


def test_validation_weights_a_metric_by_what_the_model_says_it_averages(tmp_path):
    """A metric with its own weight (e.g. moving point-steps) is the weighted mean over batches;
    a batch that gives it weight 0 (and a NaN) counts nothing."""
    t = _trainer(tmp_path, train_config(steps=1, batch_size=4))
    seen = []

    def weighted(batch):
        loss, _ = TinyRegressor.forward(t.raw_model, batch)
        i = len(seen)
        value, weight = (float("nan"), 0) if i == 0 else (float(i), i * 10)
        seen.append((value, weight))
        return loss, {"part": torch.tensor(value), "_weights": {"part": weight}}

    t.raw_model.forward = weighted
    out = t.evaluate()
    kept = [(v, w) for v, w in seen if w]
    assert len(seen) == 4 and out["samples"] == 16
    assert out["part"] == pytest.approx(sum(v * w for v, w in kept) / sum(w for _, w in kept))
    assert "_weights" not in out


def test_runs_compare_against_training_time(tmp_path):
    from amplify_wm.training.curves import compare_runs

    for name in ("a", "b"):
        _trainer(tmp_path / name, train_config()).fit()
    out = compare_runs({n: tmp_path / n / "train_log.jsonl" for n in "ab"}, tmp_path / "cmp.png", ["loss", "mae"])
    assert (tmp_path / "cmp.png").stat().st_size > 1000
    times = [t for t, _ in out["a"]["loss"]]
    assert len(times) == 2 and times[0] < times[1]  # the two validation points, at increasing time
    old = tmp_path / "old.jsonl"  # a log from before time was logged is refused, not drawn against steps
    old.write_text(json.dumps({"split": "val", "step": 4, "loss": 1.0}) + "\n")
    with pytest.raises(ValueError, match="cpu_s"):
        compare_runs({"old": old}, tmp_path / "x.png", ["loss"])


def test_ema_weights_are_saved_and_differ_from_raw(tmp_path):
    t = _trainer(tmp_path, train_config(ema=True, ema_decay=0.9))
    t.fit()
    shipped = load_pretrained(tmp_path / "model")
    raw = t.raw_model.state_dict()
    assert json.loads((tmp_path / "model/config.json").read_text())["ema"] is True
    assert any(not torch.equal(shipped.state_dict()[k], raw[k]) for k in raw)
    # The final model directory loads as the right type with the config it was built with.
    assert isinstance(shipped, TinyRegressor) and shipped.config == TinyConfig()


def test_resume_refuses_another_model_config(tmp_path):
    _trainer(tmp_path, train_config(steps=4)).fit()
    with pytest.raises(CheckpointError, match="width"):
        _trainer(tmp_path, train_config(steps=8, resume=True), model_cfg=TinyConfig(width=32)).fit()


def test_how_often_a_run_evaluates_does_not_change_its_training(tmp_path):
    """Each validation pass's DataLoader draws a seed from the global RNG; the trainer must give the
    stream back, or dropout (and a tokenizer's point sampler) would draw differently."""
    rare = _trainer(tmp_path / "rare", train_config(eval_every=8))
    rare.fit()
    often = _trainer(tmp_path / "often", train_config(eval_every=1))
    often.fit()
    assert _train_losses(tmp_path / "rare") == _train_losses(tmp_path / "often")
    a = load_file(tmp_path / "rare/model/model.safetensors")
    b = load_file(tmp_path / "often/model/model.safetensors")
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_resuming_a_finished_run_keeps_its_model_byte_for_byte(tmp_path):
    """Later stages record a model's fingerprint; resuming a finished run must not change it."""
    from amplify_wm.pretrained import fingerprint

    _trainer(tmp_path, train_config(ema=True)).fit()
    before = (tmp_path / "model/model.safetensors").read_bytes(), fingerprint(tmp_path / "model")
    world = (tmp_path / "world.json").read_text()
    _trainer(tmp_path, train_config(ema=True, resume=True)).fit()
    assert ((tmp_path / "model/model.safetensors").read_bytes(), fingerprint(tmp_path / "model")) == before
    assert (tmp_path / "world.json").read_text() == world  # it still describes the run that trained


def test_bf16_autocast_on_cpu_between_fp32_stages_of_one_process(tmp_path, monkeypatch):
    """Stages of one process may differ in precision (accelerate alone refuses a second one): bf16
    autocasts the forward pass, keeps fp32 weights and trains like fp32; the fp32 stage after it is fp32."""
    seen = []
    forward = TinyRegressor.forward

    def spy(self, batch):
        seen.append(self.net[0](batch["x"]).dtype)  # a Linear's output: bf16 under autocast
        return forward(self, batch)

    monkeypatch.setattr(TinyRegressor, "forward", spy)
    runs = {}
    for name, precision in [("fp32", "no"), ("bf16", "bf16"), ("fp32_again", "no")]:
        seen.clear()
        t = _trainer(
            tmp_path / name, train_config(steps=64, eval_every=64, save_every=64, lr=3e-2, mixed_precision=precision)
        )
        t.fit()
        assert t.accelerator.mixed_precision == precision
        runs[name] = (set(seen), t.evaluate()["loss"])
    assert runs["fp32"][0] == runs["fp32_again"][0] == {torch.float32} and runs["bf16"][0] == {torch.bfloat16}
    assert {v.dtype for v in load_file(tmp_path / "bf16/model/model.safetensors").values()} == {torch.float32}
    # the same run twice in fp32, bit for bit, around a bf16 one: nothing of bf16 stayed behind
    assert (tmp_path / "fp32/model/model.safetensors").read_bytes() == (
        tmp_path / "fp32_again/model/model.safetensors"
    ).read_bytes()
    first = json.loads((tmp_path / "bf16/train_log.jsonl").read_text().splitlines()[0])["loss"]
    assert runs["bf16"][1] < 0.1 * first and abs(runs["bf16"][1] - runs["fp32"][1]) < 0.05 * runs["fp32"][1]


def test_bf16_native_is_bf16_only_where_the_cpu_has_it_and_auto_keeps_the_cpu_in_fp32(monkeypatch, caplog):
    """Emulated bf16 autocast is far slower than fp32 (benchmarks/bench_video_precision.py): ``bf16_native`` asks for it
    only on a CPU with native bf16; an explicit ``bf16`` there is kept, with a warning."""
    import logging

    from amplify_wm.training import trainer

    assert type(trainer.cpu_has_native_bf16()) is bool  # this machine's answer, whichever it is
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    for native in (True, False):
        monkeypatch.setattr(trainer, "cpu_has_native_bf16", lambda native=native: native)
        assert trainer.resolve_mixed_precision("bf16_native") == ("bf16" if native else "no")
        assert trainer.resolve_mixed_precision("auto") == "no" and trainer.resolve_mixed_precision("no") == "no"
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger=trainer.__name__):
            assert trainer.resolve_mixed_precision("bf16") == "bf16"
        assert ("emulated and far slower" in caplog.text) is not native
    with pytest.raises(ValueError, match="fp16 needs a GPU"):
        trainer.resolve_mixed_precision("fp16")


def test_the_same_weights_save_to_the_same_bytes_in_every_process(tmp_path):
    """safetensors orders its metadata map at random per process; one key leaves nothing to order.
    With two keys, five processes agree by chance with probability 1/16."""
    code = (
        "import sys, torch; sys.path.insert(0, sys.argv[2]); from tiny_model import TinyConfig, TinyRegressor; "
        "torch.manual_seed(0); TinyRegressor(TinyConfig()).save_pretrained(sys.argv[1])"
    )
    for i in range(5):
        subprocess.run([sys.executable, "-c", code, str(tmp_path / f"m{i}"), str(TESTS)], check=True)
    files = {(tmp_path / f"m{i}/model.safetensors").read_bytes() for i in range(5)}
    assert len(files) == 1


def test_checkpoints_are_complete_and_pruned(tmp_path):
    _trainer(tmp_path, train_config(steps=8, save_every=2, keep_checkpoints=2)).fit()
    kept = sorted(p.name for p in (tmp_path / "checkpoints").iterdir())
    assert kept == ["step_000006", "step_000008"]
    ckpt = tmp_path / "checkpoints/step_000008"
    assert (ckpt / "model/model.safetensors").is_file() and (ckpt / "state/model.safetensors").is_file()
    state = json.loads((ckpt / "trainer_state.json").read_text())
    assert state["step"] == 8 and state["model_type"] == "tiny-test"


def test_nan_loss_stops_with_a_clear_error_and_saves_nothing(tmp_path):
    cfg = train_config(steps=4, batch_size=64, grad_accum=1)  # one batch holds every sample, so the NaN one too
    t = _trainer(tmp_path, cfg, data=ToyData(nan_at=5))
    with pytest.raises(FloatingPointError, match="non-finite loss at step 1"):
        t.fit()
    assert latest_checkpoint(tmp_path) is None and not (tmp_path / "model").exists()


def test_a_split_smaller_than_one_batch_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match="fewer than one batch"):
        _trainer(tmp_path, train_config(batch_size=128))


def test_two_processes_end_with_identical_weights(tmp_path):
    """`accelerate launch --cpu --num_processes 2` starts ONE process; these flags start two."""
    env = {**os.environ, "PYTHONPATH": f"{TESTS.parent}{os.pathsep}{TESTS}", "OMP_NUM_THREADS": "1"}
    accelerate = Path(sys.executable).with_name("accelerate")
    cmd = [
        str(accelerate),
        "launch",
        *TWO_PROCESSES,
        str(TESTS / "tiny_model.py"),
        str(tmp_path),
    ]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    ranks = [load_file(tmp_path / f"rank{r}.safetensors") for r in range(2)]
    assert int(ranks[0]["world"]) == 2 == int(ranks[1]["world"])
    weights = [k for k in ranks[0] if k not in ("seen", "world")]
    assert all(torch.equal(ranks[0][k], ranks[1][k]) for k in weights)
    # Each rank trained on its own shard of every batch.
    seen0, seen1 = (set(r["seen"].tolist()) for r in ranks)
    assert seen0 and seen1 and seen0 != seen1
    # The trained weights moved away from the shared initialisation.
    seed_everything(0)
    init = TinyRegressor(TinyConfig()).state_dict()
    assert any(not torch.equal(init[k], ranks[0][k]) for k in weights)
    info = [json.loads((tmp_path / f"rank{r}.json").read_text()) for r in range(2)]
    # Dropout is seeded per rank: the ranks draw different noise (the same weights, by DDP).
    assert info[0]["dropout"] != info[1]["dropout"]
    # Validation scored every held-out sample exactly once across the ranks...
    val0, val1 = info[0]["val_seen"], info[1]["val_seen"]
    assert sorted(val0 + val1) == list(range(VAL_SIZE)) and not set(val0) & set(val1)
    assert info[0]["val_result"]["samples"] == VAL_SIZE == info[1]["val_result"]["samples"]
    # ... and reports the mean over all of them, as one process would compute it.
    model = TinyRegressor(TinyConfig()).eval()
    model.load_state_dict({k: ranks[0][k] for k in weights})
    val = ToyData(VAL_SIZE, seed=1)
    with torch.no_grad():
        mae = (model.net(val.x).squeeze(-1) - val.y).abs().mean()
    assert info[0]["val_result"]["mae"] == pytest.approx(float(mae), rel=1e-5)
    assert info[0]["val_result"] == info[1]["val_result"]
    # The cache: each rank encoded its own half, at the same time, and the joined file holds every sample in order.
    enc0, enc1 = info[0]["encoded"], info[1]["encoded"]
    assert sorted(enc0 + enc1) == list(range(CACHE_SIZE)) and not set(enc0) & set(enc1)
    assert info[0]["encode_start"] < info[1]["encode_end"] and info[1]["encode_start"] < info[0]["encode_end"]
    with h5py.File(info[0]["cache"], "r") as f:
        np.testing.assert_array_equal(f["x"][:], ToyData(CACHE_SIZE, seed=2).x.numpy())
    assert not list(tmp_path.glob(".cache*"))  # no shard left behind


def test_learning_curves_are_drawn_next_to_the_run(tmp_path):
    from PIL import Image

    from amplify_wm.training.curves import read_log

    _trainer(tmp_path, train_config()).fit()
    png = tmp_path / "learning_curves.png"
    with Image.open(png) as im:
        assert im.format == "PNG" and im.size[0] > 300
        assert len(set(np.asarray(im.convert("L")).ravel().tolist())) > 10  # something is drawn
    log = read_log(tmp_path / "train_log.jsonl")
    assert [s for s, _ in log["val"]["loss"]] == [4, 8]  # the validation points it plots
    assert len(log["train"]["loss"]) == 8 and "mae" in log["val"]


def test_a_finished_fit_leaves_no_loader_worker_alive(tmp_path):
    """Workers of a finished training are shut down when it returns, not when the garbage collector
    finds its batch generator stages later (a main job paid ~5 s a worker for that)."""
    import gc
    import multiprocessing

    before = set(multiprocessing.active_children())
    gc.disable()  # only fit's own shutdown may end them
    try:
        _trainer(tmp_path / "run", train_config(num_workers=2, steps=3)).fit()
        assert set(multiprocessing.active_children()) <= before
    finally:
        gc.enable()


def _loader_start_method(out: str) -> str:
    """In a process of its own: how this trainer's loader starts its workers."""
    import multiprocessing

    loader = _trainer(Path(out), train_config(num_workers=2, steps=1)).loader
    return (loader.multiprocessing_context or multiprocessing.get_context()).get_start_method()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="fork is the workers' start method on Linux only")
def test_a_spawned_training_forks_its_loader_workers(tmp_path):
    """A training in a spawned process (``train_side_by_side``) would spawn its loader workers too,
    each importing torch and the package again at every epoch; on Linux they are forked."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        assert pool.submit(_loader_start_method, str(tmp_path / "run")).result() == "fork"


def test_cached_rows_read_on_demand_and_travel_to_workers(tmp_path):
    import copy

    import h5py

    from amplify_wm.data.cache import CachedRows

    with h5py.File(tmp_path / "c.h5", "w") as f:
        f["feats"] = np.arange(12, dtype=np.float16).reshape(3, 4)
    rows = CachedRows(tmp_path / "c.h5", "feats")
    assert torch.equal(rows[1], torch.tensor([4.0, 5.0, 6.0, 7.0]))  # float32, one row
    moved = copy.deepcopy(rows)  # as pickling to a worker does: the open handle stays behind
    assert moved._h5 is None and torch.equal(moved[2], rows[2])


def test_validation_scores_two_models_on_the_same_spread_samples_with_the_same_draws(tmp_path):
    """eval_batches picks samples spread over the whole split, and a model's own random draws in
    validation (a diffusion model's timesteps and noise) are the same for every model and every evaluation."""
    cfg = train_config(eval_batches=2, batch_size=3)  # 6 of 40 samples
    records = []
    for seed in (0, 1):
        seed_everything(seed)
        model = TinyRegressor(TinyConfig(dropout=0.0))
        trainer = Trainer(model, ToyData(), ToyData(40, seed=1), cfg, tmp_path / f"m{seed}")
        seen, draws = [], []

        def spy(batch, forward=model.forward, seen=seen, draws=draws):
            seen.extend(batch["index"].tolist())
            draws.append(torch.randint(0, 100, (len(batch["index"]),)))  # as a diffusion model draws its timesteps
            return forward(batch)

        model.forward = spy
        before = torch.random.get_rng_state()
        trainer.evaluate()
        trainer.evaluate()
        assert torch.equal(torch.random.get_rng_state(), before)  # training's stream is untouched
        records.append((seen, torch.cat(draws)))
    (seen0, draws0), (seen1, draws1) = records
    assert seen0 == seen1 == [0, 8, 16, 23, 31, 39] * 2  # spread to the split's last sample, not 0-5
    assert torch.equal(draws0, draws1)  # the same draws for both models ...
    assert torch.equal(draws0[:6], draws0[6:])  # ... and at every evaluation
