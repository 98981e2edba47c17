"""A tiny model, dataset and trainer config for trainer tests (imported by tests and by the
multi-process script), and the command-line pieces the command tests share.

The model has dropout, so an exact resume must restore the RNG state too.
"""

from __future__ import annotations

import dataclasses
import sys

import torch
from torch import nn

from amplify_wm.pretrained import PretrainedModel
from amplify_wm.training.trainer import TrainConfig


@dataclasses.dataclass
class TinyConfig:
    width: int = 16
    dropout: float = 0.2


class TinyRegressor(PretrainedModel):
    model_type = "tiny-test"
    config_class = TinyConfig

    def __init__(self, config: TinyConfig):
        super().__init__(config)
        self.net = nn.Sequential(
            nn.Linear(4, config.width), nn.GELU(), nn.Dropout(config.dropout), nn.Linear(config.width, 1)
        )

    def forward(self, batch):
        pred = self.net(batch["x"]).squeeze(-1)
        loss = (pred - batch["y"]).pow(2).mean()
        return loss, {"mae": (pred - batch["y"]).abs().mean()}


class ToyData(torch.utils.data.Dataset):
    def __init__(self, n: int = 64, seed: int = 0, nan_at: int | None = None):
        g = torch.Generator().manual_seed(seed)
        self.x = torch.randn(n, 4, generator=g)
        self.y = self.x @ torch.tensor([1.0, -2.0, 0.5, 3.0]) + 0.1 * torch.randn(n, generator=g)
        if nan_at is not None:
            self.x[nan_at] = float("nan")

    def __len__(self):
        return len(self.x)

    def __getitem__(self, i):
        return {"x": self.x[i], "y": self.y[i], "index": torch.tensor(i)}


def train_config(**kw) -> TrainConfig:
    """8 steps of 4 x 2 samples, evaluated and saved every 4; no loader workers, tracker or progress bar."""
    base = dict(
        steps=8,
        batch_size=4,
        grad_accum=2,
        lr=1e-2,
        warmup_steps=2,
        eval_every=4,
        save_every=4,
        log_every=1,
        num_workers=0,
        tracker="none",
        progress=False,
    )
    return TrainConfig(**{**base, **kw})


VAL_SIZE = 17  # odd, and not a multiple of the batch: a silent drop_last would show
CACHE_SIZE = 23


# ---------------------------------------------------------------------- the command tests' pieces
# The command line's trainer settings for a test: no loader workers, no tracker, no progress bar.
QUIET = ["--train.num_workers", "0", "--train.tracker", "none", "--train.progress", "false"]
# `accelerate launch` flags that really start two CPU processes (`--cpu --num_processes 2` starts one).
TWO_PROCESSES = ["--multi_gpu", "--num_processes", "2", "--num_machines", "1"]
TWO_PROCESSES += ["--mixed_precision", "no", "--dynamo_backend", "no"]
# A one-layer, 32-wide forward model reading its images at 64 px; 2 steps of 4 windows.
TINY_FORWARD = ["--model.cond.vision_input_size", "64", "--model.hidden", "32", "--model.layers", "1"]
TINY_FORWARD += ["--model.heads", "2", "--train.steps", "2", "--train.batch_size", "4"]
# A one-layer, 32-wide inverse model on a 16-wide CNN.
TINY_INVERSE = ["--model.hidden", "32", "--model.heads", "2", "--model.layers", "1"]
TINY_INVERSE += ["--model.vision.vision_width", "16"]


def data_args(data, tracks) -> list[str]:
    """A command's data flags: the demos in ``data``, their tracks in ``tracks``, no validation split."""
    return ["--data.data", str(data), "--data.tracks", str(tracks), "--data.val_fraction", "0"]


if __name__ == "__main__":  # multi-process check: python tiny_model.py OUT_DIR, under accelerate / torchrun
    import json
    import time
    from pathlib import Path

    from safetensors.torch import save_file

    from amplify_wm.data.cache import build_sharded_cache
    from amplify_wm.training.trainer import Trainer, seed_everything

    out = sys.argv[1]
    seed_everything(0)
    model = TinyRegressor(TinyConfig())
    cfg = train_config(steps=6, eval_every=3, save_every=3)
    trainer = Trainer(model, ToyData(), ToyData(VAL_SIZE, seed=1), cfg, out)
    rank = trainer.accelerator.process_index
    seen, dropout_noise = [], []
    forward = model.forward

    def spy(batch):
        seen.extend(batch["index"].tolist())
        if model.training and not dropout_noise:  # the first dropout mask this rank draws
            dropout_noise.append(torch.nn.functional.dropout(torch.ones(32), 0.5).tolist())
        return forward(batch)

    model.forward = spy
    trainer.fit()
    weights = {k: v.contiguous() for k, v in trainer.raw_model.state_dict().items()}
    weights["seen"] = torch.tensor(seen)
    weights["world"] = torch.tensor(trainer.accelerator.num_processes)
    save_file(weights, f"{out}/rank{rank}.safetensors")
    # Validation once more: which samples this rank scored, and the result over all ranks.
    seen.clear()
    result = trainer.evaluate()
    # A cache built by both ranks at once: which samples each encoded, and when.
    encoded, times = [], []

    def encode(batch):
        t0 = time.perf_counter()
        time.sleep(0.1)  # slow enough that ranks taking turns could not overlap
        encoded.extend(batch["index"].tolist())
        times.append((t0, time.perf_counter()))
        return batch["x"]

    cache = build_sharded_cache(
        Path(out) / "cache.h5", "x", ToyData(CACHE_SIZE, seed=2), encode, "float32", batch_size=4
    )
    Path(f"{out}/rank{rank}.json").write_text(
        json.dumps(
            {
                "val_seen": seen,
                "val_result": result,
                "encoded": encoded,
                "encode_start": times[0][0],
                "encode_end": times[-1][1],
                "dropout": dropout_noise[0],
                "cache": str(cache),
            }
        )
    )
