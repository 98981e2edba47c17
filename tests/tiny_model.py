"""A tiny model and dataset for trainer tests (imported by tests and by the multi-process script).

The model has dropout, so an exact resume must restore the RNG state too.
"""

from __future__ import annotations

import dataclasses
import sys

import torch
from torch import nn

from amplify_wm.training.checkpoint import PretrainedModel


@dataclasses.dataclass
class TinyConfig:
    width: int = 16
    dropout: float = 0.2


class TinyRegressor(PretrainedModel):
    model_type = "tiny-test"
    config_class = TinyConfig

    def __init__(self, config: TinyConfig):
        super().__init__(config)
        self.net = nn.Sequential(nn.Linear(4, config.width), nn.GELU(), nn.Dropout(config.dropout),
                                 nn.Linear(config.width, 1))  # fmt: skip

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


if __name__ == "__main__":  # multi-process check: python tiny_model.py OUT_DIR, under accelerate / torchrun
    from safetensors.torch import save_file

    from amplify_wm.training.trainer import Trainer, TrainConfig, seed_everything

    out = sys.argv[1]
    seed_everything(0)
    model = TinyRegressor(TinyConfig())
    cfg = TrainConfig(steps=6, batch_size=4, grad_accum=2, lr=1e-2, warmup_steps=2, eval_every=3, save_every=3,
                      log_every=1, num_workers=0, tracker="none", progress=False)  # fmt: skip
    trainer = Trainer(model, ToyData(), ToyData(16, seed=1), cfg, out)
    seen = []
    forward = model.forward

    def spy(batch):
        seen.extend(batch["index"].tolist())
        return forward(batch)

    model.forward = spy
    trainer.fit()
    rank = trainer.accelerator.process_index
    weights = {k: v.contiguous() for k, v in trainer.raw_model.state_dict().items()}
    weights["seen"] = torch.tensor(seen)
    weights["world"] = torch.tensor(trainer.accelerator.num_processes)
    save_file(weights, f"{out}/rank{rank}.safetensors")
