"""Every `train` command runs unchanged under two processes, and both processes really train.

Each test launches `python -m amplify_wm.cli train <stage>` on the tiny Meta-World fixtures with two
CPU processes - `accelerate launch` with the flags that really start two (``accelerate_launch``), or
`torchrun` - one stage per launch, 2-4 optimizer steps. An exit status of 0 proves little (a process that trained alone
also exits 0), so every test reads the run's `world.json`, which the trainer writes from values
gathered from each rank: two processes, each rank read its own `batch_size x grad_accum` samples
per step, and both hold the same weights at the end (the gradients were synchronised). The saved
model then loads.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import torch

import policy.inverse  # noqa: F401  (registers the model types that load_pretrained reads)
import video_diffusion.model  # noqa: F401
from amplify_wm.pretrained import load_pretrained

TESTS = Path(__file__).parent
ROOT = TESTS.parent
sys.path.insert(0, str(TESTS))
from policy_stages import make_forward, make_tokenizer  # noqa: E402
from tiny_model import QUIET, TINY_FORWARD, TINY_INVERSE, TWO_PROCESSES, data_args  # noqa: E402

BIN = Path(sys.executable).parent
# Each process gets one OpenMP thread: two processes x two threads on two cores ran ~5x slower.
ENV = {**os.environ, "OMP_NUM_THREADS": "1"}


def _port() -> int:
    """A free TCP port for the rendezvous, so a launch never meets another run's."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def accelerate_launch(*args: str) -> list[str]:
    """`accelerate launch` that really starts two CPU processes (`--cpu` starts one)."""
    return [
        str(BIN / "accelerate"),
        "launch",
        *TWO_PROCESSES,
        "--main_process_port",
        str(_port()),
        "-m",
        "amplify_wm.cli",
        *args,
    ]


def torchrun(*args: str) -> list[str]:
    return [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--nnodes",
        "1",
        "--nproc_per_node",
        "2",
        "--master_port",
        str(_port()),
        "-m",
        "amplify_wm.cli",
        *args,
    ]


def run(cmd: list[str]) -> None:
    proc = subprocess.run(cmd, env=ENV, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-4000:]


def check_both_ranks_trained(run_dir: Path, steps: int, batch_size: int, grad_accum: int = 1):
    """`world.json`: two processes, each read its share of every step, and they end in sync."""
    world = json.loads((run_dir / "world.json").read_text())
    assert world["world_size"] == 2 and world["backend"] == "gloo", world
    assert world["step"] == steps and world["total_batch"] == batch_size * grad_accum * 2
    assert world["samples_per_rank"] == [steps * grad_accum * batch_size] * 2  # both ranks read, equally
    a, b = world["weights_checksum_per_rank"]
    assert a == b, world  # identical weights: the gradients were averaged across the ranks
    state = run_dir / f"checkpoints/step_{steps:06d}/state"
    assert (state / "random_states_0.pkl").is_file() and (state / "random_states_1.pkl").is_file()
    return load_pretrained(run_dir / "model")


@pytest.fixture(scope="module")
def stages(tmp_path_factory) -> dict[str, Path]:
    """A tiny (untrained) tokenizer and a forward model on its codes: the inputs of the later stages."""
    root = tmp_path_factory.mktemp("stages")
    tok = make_tokenizer(root / "tokenizer")
    return {"tokenizer": tok, "forward": make_forward(root / "forward", tok)}


def test_tokenizer_under_accelerate_launch(mw_data, mw_tracks, tmp_path):
    run(
        accelerate_launch(
            "train",
            "tokenizer",
            "--config",
            "configs/tokenizer/tiny.yaml",
            *data_args(mw_data, mw_tracks),
            "--model.hidden",
            "32",
            "--model.heads",
            "2",
            "--train.steps",
            "2",
            "--train.batch_size",
            "2",
            "--train.grad_accum",
            "2",
            "--train.save_every",
            "2",
            *QUIET,
            "--out_dir",
            str(tmp_path / "run"),
        )
    )
    model = check_both_ranks_trained(tmp_path / "run", steps=2, batch_size=2, grad_accum=2)
    assert model.model_type == "tokenizer"


def _train(stage: str, mw_data, mw_tracks, tmp_path, *args: str) -> list[str]:
    """`train <stage>` on its tiny preset and the fixtures with ``args``, saved at step 2, caching under
    ``tmp_path/cache`` and writing ``tmp_path/run``."""
    return [
        "train",
        stage,
        "--config",
        f"configs/{stage}/tiny.yaml",
        *data_args(mw_data, mw_tracks),
        *args,
        "--train.save_every",
        "2",
        *QUIET,
        "--cache_dir",
        str(tmp_path / "cache"),
        "--out_dir",
        str(tmp_path / "run"),
    ]


# Forward model and regression baseline: a frozen (random) ResNet-18 at 64 px, so the image-token
# cache is built too - each rank encodes its half (amplify_wm.data.cache.build_sharded_cache).
def test_forward_model_under_accelerate_launch(mw_data, mw_tracks, stages, tmp_path):
    tokenizer = ["--tokenizer", str(stages["tokenizer"])]
    frozen = [
        "--model.cond.vision_arch",
        "resnet18",
        "--model.cond.vision_frozen",
        "true",
        "--model.cond.augment_shift",
        "0",
    ]
    run(accelerate_launch(*_train("forward", mw_data, mw_tracks, tmp_path, *tokenizer, *TINY_FORWARD, *frozen)))
    model = check_both_ranks_trained(tmp_path / "run", steps=2, batch_size=4)
    assert model.model_type == "forward"
    assert list((tmp_path / "cache").glob("vision_*.h5")) and not list((tmp_path / "cache").glob(".*shard*"))


def test_regressor_under_torchrun(mw_data, mw_tracks, tmp_path):
    run(torchrun(*_train("regressor", mw_data, mw_tracks, tmp_path, *TINY_FORWARD)))
    model = check_both_ranks_trained(tmp_path / "run", steps=2, batch_size=4)
    assert model.model_type == "track_regressor"


def test_inverse_with_codes_both_phases_under_torchrun(mw_data, mw_tracks, stages, tmp_path):
    """Phase 1 on the tokenizer's codes, phase 2 on the forward model's plans; both caches rank-sharded."""
    out = tmp_path / "run"
    stage_args = ["--tokenizer", str(stages["tokenizer"]), "--forward", str(stages["forward"]), *TINY_INVERSE]
    steps = ["--train.steps", "2", "--finetune_steps", "2", "--train.batch_size", "4"]
    run(torchrun(*_train("inverse", mw_data, mw_tracks, tmp_path, *stage_args, *steps)))
    for phase in ("phase1", "phase2"):
        check_both_ranks_trained(out / phase, steps=2, batch_size=4)
    model = load_pretrained(out / "model")
    assert model.model_type == "inverse" and model.use_codes and model.config.forward_fingerprint


def test_video_model_under_accelerate_launch(mw_data, mw_tracks, tmp_path):
    from amplify_wm.models.tokenizer import MotionTokenizer, TokenizerConfig

    torch.manual_seed(0)
    tok = MotionTokenizer(TokenizerConfig(hidden=16, heads=2, fsq_levels=[4, 4])).save_pretrained(tmp_path / "tok")
    args = ["--data.views", "[corner, corner2]", "--tokenizer", str(tok), "--model.image_size", "[16, 16]"]
    steps = ["--train.steps", "2", "--train.batch_size", "2"]
    run(accelerate_launch(*_train("video", mw_data, mw_tracks, tmp_path, *args, *steps)))
    model = check_both_ranks_trained(tmp_path / "run", steps=2, batch_size=2)
    assert model.model_type == "video_diffusion" and model.config.use_motion and model.config.codebook_size == 16
