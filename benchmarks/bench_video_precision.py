"""Video training step in float32 against bf16 autocast on this CPU, printed as JSON.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_video_precision.py \
        [--config configs/video/experiments64.yaml] [--steps 4] [--batch 8] [--precisions fp32 bf16] [--threads 1]

``train.mixed_precision bf16`` makes the trainer enter accelerate's autocast, which on a CPU is
``torch.autocast("cpu", dtype=torch.bfloat16)``: convolutions and matrix products run in bf16
(oneDNN uses the CPU's AVX-512 BF16 instructions where it has them), the weights, the optimiser
and the loss stay float32. This measures what that buys for the preset's model:

1. The model of ``--config``, built as ``train video`` builds it (``build_video_model``: the
   preset's tokenizer, text encoder and seed), on ``--batch`` real training clips of its data.
2. Training steps (forward + backward + AdamW step), float32 and bf16 interleaved A B A B on the
   same batches from two copies of the same initial weights, so the machine's load falls on both
   alike; the median seconds per step of each and their ratio.
3. What bf16 changes numerically, on one batch with the same noise and timesteps: the loss and
   the gradient of the float32 and the bf16 pass (relative difference, cosine of the gradients).
4. Peak resident memory.

``--precisions fp32`` times float32 alone (no bf16 model, no numerics): the step's cost on a CPU
where bf16 is emulated, without waiting on the emulated steps (minutes each on an AVX2 CPU).

``--synthetic``: no data or tokenizer needed (a machine where the experiments dataset is not made):
the preset's model without motion codes (the text-only baseline, the same UNet) on random clips of
the preset's shapes. Speed depends on the shapes, not the pixels; the numerics are then those of
random inputs. The JSON says which, and whether the CPU has native bf16 (oneDNN's check, which the
trainer's ``mixed_precision bf16_native`` reads): without it bf16 autocast is emulated and slower.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import dataclasses
import json
import resource
import sys
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from amplify_wm.config import load_config  # noqa: E402
from amplify_wm.training.trainer import cpu_has_native_bf16, default_collate  # noqa: E402
from video_diffusion.data import make_clips  # noqa: E402
from video_diffusion.model import TEXT_MASK, TEXT_TOKENS, VIDEO  # noqa: E402
from video_diffusion.train import TrainVideoConfig, build_video_model  # noqa: E402


def median(xs):
    return sorted(xs)[len(xs) // 2]


def synthetic_batches(model_cfg, batch: int, count: int) -> list[dict]:
    """``count`` batches of random clips and text token states of the preset's shapes (seeded)."""
    g = torch.Generator().manual_seed(0)
    b, f, (h, w), n = batch, model_cfg.future_frames, model_cfg.image_size, model_cfg.max_text_tokens
    return [
        {
            VIDEO: torch.rand(b, 1 + f, 3, h, w, generator=g) * 2 - 1,
            TEXT_TOKENS: torch.randn(b, n, model_cfg.text_dim, generator=g),
            TEXT_MASK: torch.ones(b, n, dtype=torch.bool),
        }
        for _ in range(count)
    ]


def precision(name: str):
    """The context the trainer's ``mixed_precision`` enters on a CPU."""
    return torch.autocast("cpu", dtype=torch.bfloat16) if name == "bf16" else contextlib.nullcontext()


def train_step(model, opt, batch, name: str, seed: int) -> tuple[float, float]:
    torch.manual_seed(seed)  # the same noise, timesteps and CFG drops for both precisions
    t0 = time.perf_counter()
    with precision(name):
        loss, _ = model(batch)
    loss.backward()
    opt.step()
    opt.zero_grad(set_to_none=True)
    return time.perf_counter() - t0, float(loss.detach())


def gradient(model, batch, seed: int, context=None) -> tuple[float, torch.Tensor]:
    """The loss and the flattened gradient of one pass on ``batch`` inside ``context`` (a precision,
    say), with the noise and timesteps of ``seed``."""
    model.zero_grad(set_to_none=True)
    torch.manual_seed(seed)
    with context or contextlib.nullcontext():
        loss, _ = model(batch)
    loss.backward()
    flat = torch.cat([p.grad.flatten() for p in model.parameters() if p.grad is not None]).double()
    model.zero_grad(set_to_none=True)
    return float(loss.detach()), flat


def text_only(cfg: TrainVideoConfig) -> TrainVideoConfig:
    """The preset's model without motion codes (the text-only baseline, the same UNet): no tokenizer."""
    return dataclasses.replace(cfg, model=dataclasses.replace(cfg.model, use_motion=False), tokenizer=None)


def run_header(args: argparse.Namespace, model_cfg, model, batches: str) -> dict:
    """What a step benchmark of the video model ran: the preset, threads, batch and the model's shapes."""
    return {
        "config": args.config,
        "threads": torch.get_num_threads(),
        "batch": args.batch,
        "timed_steps": args.steps,
        "image_size": list(model_cfg.image_size),
        "frames_generated": model_cfg.future_frames,
        "parameters": sum(p.numel() for p in model.parameters()),
        "batches": batches,
    }


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    parser.add_argument("--config", default="configs/video/experiments64.yaml")
    parser.add_argument("--steps", type=int, default=4)  # timed steps per precision (after one warm-up each)
    parser.add_argument("--batch", type=int, default=8)
    parser.add_argument("--synthetic", action="store_true", help="random clips, text-only model (see above)")
    parser.add_argument("--precisions", nargs="+", default=["fp32", "bf16"], choices=["fp32", "bf16"])
    parser.add_argument("--threads", type=int, default=1)
    return parser.parse_args()


def model_and_batches(args: argparse.Namespace):
    """(config, model, batches): the preset's model and real clips (``--synthetic``: random clips of
    their shapes)."""
    cfg = load_config(TrainVideoConfig, ROOT / args.config)
    if args.synthetic:
        cfg = text_only(cfg)
    cfg, fp32, text, tok = build_video_model(cfg)
    if args.synthetic:
        return cfg, fp32, synthetic_batches(cfg.model, args.batch, args.steps + 1)
    g = torch.Generator().manual_seed(0)
    train = make_clips(cfg.data, "train", cfg.model, text, cfg.cache_dir, tok)
    batches = [
        default_collate([train[j] for j in torch.randint(0, len(train), (args.batch,), generator=g).tolist()])
        for _ in range(args.steps + 1)
    ]
    return cfg, fp32, batches


def numerics(model, batch) -> dict:
    """What bf16 changes in the loss and the gradient of one batch, the same noise and timesteps."""
    loss32, grad32 = gradient(model, batch, seed=1, context=precision("fp32"))
    loss16, grad16 = gradient(model, batch, seed=1, context=precision("bf16"))
    return {
        "loss_fp32": loss32,
        "loss_bf16": loss16,
        "loss_relative_difference": abs(loss16 - loss32) / abs(loss32),
        "gradient_relative_difference": float((grad16 - grad32).norm() / grad32.norm()),
        "gradient_cosine": float(torch.nn.functional.cosine_similarity(grad16, grad32, dim=0)),
    }


def interleaved_steps(fp32, batches: list[dict], names: list[str], lr: float) -> dict[str, list[float]]:
    """Seconds per training step of each precision, A B A B from copies of the same initial weights."""
    models = {name: fp32 if i == 0 else copy.deepcopy(fp32) for i, name in enumerate(dict.fromkeys(names))}
    opts = {k: torch.optim.AdamW(m.parameters(), lr=lr) for k, m in models.items()}
    seconds = {k: [] for k in models}
    for i, batch in enumerate(batches):
        for name in models:
            dt, _ = train_step(models[name], opts[name], batch, name, seed=100 + i)
            if i:  # the first step of each pays for allocation
                seconds[name].append(dt)
    return seconds


def main() -> None:
    args = parse_args()
    torch.set_num_threads(args.threads)
    # 1. The preset's model and real clips (or, --synthetic, random clips of their shapes).
    cfg, fp32, batches = model_and_batches(args)
    # 3. (first, on the untrained weights) what bf16 changes in the loss and the gradient.
    fp32.train()
    both = set(args.precisions) == {"fp32", "bf16"}
    changes = numerics(fp32, batches[0]) if both else None
    # 2. Interleaved steps from the same initial weights.
    seconds = interleaved_steps(fp32, batches, args.precisions, cfg.train.lr)
    step = {k: median(v) for k, v in seconds.items()}
    # 4. The JSON.
    cpuinfo = Path("/proc/cpuinfo")
    result = {
        **run_header(
            args,
            cfg.model,
            fp32,
            "synthetic (random clips, text-only model)" if args.synthetic else "real training clips",
        ),
        "cpu_has_avx512_bf16": "avx512_bf16" in cpuinfo.read_text() if cpuinfo.exists() else None,
        "cpu_native_bf16": cpu_has_native_bf16(),
        "seconds_per_step": step,
        "all_seconds": seconds,
        "speedup_bf16_vs_fp32": step["fp32"] / step["bf16"] if both else None,
        "numerics_one_batch": changes,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
