"""A tiny model and dataset for trainer tests (imported by tests and by the multi-process script).

The model has dropout, so an exact resume must restore the RNG state too.
"""

from __future__ import annotations

import dataclasses
import sys

import torch
from torch import nn

from amplify_wm.pretrained import PretrainedModel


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


VAL_SIZE = 17  # odd, and not a multiple of the batch: a silent drop_last would show
CACHE_SIZE = 23


if __name__ == "__main__":  # multi-process check: python tiny_model.py OUT_DIR, under accelerate / torchrun
    import json
    import time
    from pathlib import Path

    from safetensors.torch import save_file

    from amplify_wm.data.cache import build_sharded_cache
    from amplify_wm.training.trainer import TrainConfig, Trainer, seed_everything

    out = sys.argv[1]
    seed_everything(0)
    model = TinyRegressor(TinyConfig())
    cfg = TrainConfig(
        steps=6,
        batch_size=4,
        grad_accum=2,
        lr=1e-2,
        warmup_steps=2,
        eval_every=3,
        save_every=3,
        log_every=1,
        num_workers=0,
        tracker="none",
        progress=False,
    )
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
