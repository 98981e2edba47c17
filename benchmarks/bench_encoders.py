"""Cost of one training step of the experiments forward model with each image encoder, as JSON.

    .venv/bin/python benchmarks/bench_encoders.py [--repeats 5]

The three encoders of the encoder comparison (scripts/experiments/encoders.sh), on the `experiments` forward preset
(batch 32, hidden 128, 4 layers): the compact CNN trained end to end (the preset), ResNet-18
trained end to end at 128 px (lr scale 0.1 does not change the cost), and the frozen random
ResNet-18 at 224 px, whose tokens are read from the cache (49 x 512 fp16 per sample), so its
step runs on cached features. One step = forward + backward + AdamW step, random shifts on.
The configurations are interleaved in the same process, so the ratios hold on a shared machine;
medians of `repeats` timings (wall and this process's CPU time) after a warm-up step each. The
one-off cost of filling the frozen encoder's cache is measured too (per 32 frames). Peak RSS.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from amplify_wm.commands.forward import TrainForwardConfig  # noqa: E402
from amplify_wm.config import load_config  # noqa: E402
from amplify_wm.data import keys  # noqa: E402
from amplify_wm.models.forward import CODES, IMAGE_FEATURES, TEXT_EMB, ForwardModel  # noqa: E402

ENCODERS = {  # name -> overrides of model.cond (the comparison's three runs)
    "cnn": {},
    "resnet18_trained": {"vision_arch": "resnet18", "vision_input_size": 128, "vision_lr_scale": 0.1},
    "resnet18_frozen_random": {"vision_arch": "resnet18", "vision_frozen": True, "augment_shift": 0},
}


def build(overrides: dict) -> ForwardModel:
    cfg = load_config(TrainForwardConfig, ROOT / "configs/forward/experiments.yaml").model
    cond = type(cfg.cond)(**{**cfg.cond.__dict__, "text_dim": 384, **overrides})
    torch.manual_seed(0)
    model = ForwardModel(type(cfg)(**{**cfg.__dict__, "cond": cond}))
    if model.config.code_inputs == "tokenizer":
        model.set_code_table(torch.randn(model.config.codebook_size, model.config.code_dim))
    return model


def batch(model: ForwardModel, b: int) -> dict:
    c, g = model.config, torch.Generator().manual_seed(0)
    out = {
        TEXT_EMB: torch.randn(b, c.cond.text_dim, generator=g),
        CODES: torch.randint(0, c.codebook_size, (b, c.code_length), generator=g),
    }
    images = torch.randint(0, 256, (b, 1, *c.cond.image_size, 3), dtype=torch.uint8, generator=g)
    if c.cond.vision_frozen:  # training reads the cached tokens, stored as float16
        out[IMAGE_FEATURES] = model.cond.image_tokens(images).to(torch.float16)
    else:
        out[keys.IMAGES] = images
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--batch", type=int, default=32)
    args = ap.parse_args()
    setups = {}
    for name, over in ENCODERS.items():
        model = build(over).train()
        opt = torch.optim.AdamW([p for p in model.parameters() if p.requires_grad], lr=1e-3)
        setups[name] = (model, opt, batch(model, args.batch))
    wall = {n: [] for n in setups}
    cpu = {n: [] for n in setups}
    for r in range(args.repeats + 1):  # round 0 warms up
        for name, (model, opt, b) in setups.items():
            t0, c0 = time.perf_counter(), time.process_time()
            loss, _ = model(b)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            if r:
                wall[name].append(time.perf_counter() - t0)
                cpu[name].append(time.process_time() - c0)
    med = lambda xs: sorted(xs)[len(xs) // 2]  # noqa: E731
    # The frozen encoder's one-off cost: its tokens for one batch of frames (filling the cache).
    frozen = setups["resnet18_frozen_random"][0]
    images = torch.randint(0, 256, (args.batch, 1, 128, 128, 3), dtype=torch.uint8)
    fill = []
    with torch.no_grad():
        for _ in range(3):
            t0 = time.perf_counter()
            frozen.cond.image_tokens(images)
            fill.append(time.perf_counter() - t0)
    base = med(wall["cnn"])
    print(
        json.dumps(
            {
                "batch": args.batch,
                "repeats": args.repeats,
                "threads": torch.get_num_threads(),
                "step_wall_s": {n: round(med(v), 4) for n, v in wall.items()},
                "step_cpu_s": {n: round(med(v), 4) for n, v in cpu.items()},
                "step_wall_ratio_to_cnn": {n: round(med(v) / base, 2) for n, v in wall.items()},
                "trainable_parameters": {
                    n: sum(p.numel() for p in m.parameters() if p.requires_grad) for n, (m, _, _) in setups.items()
                },
                "frozen_cache_fill_s_per_batch": round(med(fill), 4),
                "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
