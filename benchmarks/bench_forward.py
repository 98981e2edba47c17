"""Forward-model speed on this machine, printed as JSON.

    .venv/bin/python benchmarks/bench_forward.py

1. The sampling loop alone (the image tokens are given, as from the cache or an encoder run once
   per observation): one 15-code greedy plan per sample at batch 1 and batch 32 (an evaluation
   batch, or one observation per parallel environment), at the `paper` and `tiny` presets, with
   the KV cache and with full recomputation (the reference), interleaved in the same run; the
   ratio, codes/s and whether the plans are identical.
2. At batch 1 a roofline measured in the same run: the prefix pass's FLOPs / the measured fp32
   matmul throughput, plus one read of the decoder's weights per further code / the measured
   memory bandwidth (a GEMV over a weight-sized matrix; and a plain sum over 1 GB). The achieved
   cached time is printed next to it.
3. Training samples/s (forward + backward + AdamW step) on cached frozen image tokens (the
   training path when the encoder is frozen) and, for `tiny`, end to end from raw frames.
4. Peak resident memory.

ImageNet weights are not on this machine; the encoder is built with `vision_weights none`,
which has the same cost.
"""

from __future__ import annotations

import json
import resource
import sys
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from _common import train_step_seconds  # noqa: E402

from amplify_wm.commands.forward import TrainForwardConfig  # noqa: E402
from amplify_wm.config import load_config  # noqa: E402
from amplify_wm.data import keys  # noqa: E402
from amplify_wm.models.forward import CODES, IMAGE_FEATURES, TEXT_EMB, ForwardModel  # noqa: E402


def median(xs):
    return sorted(xs)[len(xs) // 2]


def build(preset: str) -> ForwardModel:
    cfg = load_config(TrainForwardConfig, ROOT / f"configs/forward/{preset}.yaml").model
    cond = dict(cfg.cond.__dict__, vision_weights="none", text_dim=384)
    cfg = type(cfg)(**{**cfg.__dict__, "cond": type(cfg.cond)(**cond)})
    torch.manual_seed(0)
    return ForwardModel(cfg)


def inputs(model: ForwardModel, b: int) -> dict:
    c = model.config
    g = torch.Generator().manual_seed(0)
    return {
        keys.IMAGES: torch.randint(
            0, 256, (b, c.cond.num_views, *c.cond.image_size, 3), dtype=torch.uint8, generator=g
        ),
        TEXT_EMB: torch.randn(b, c.cond.text_dim, generator=g),
        CODES: torch.randint(0, c.codebook_size, (b, c.code_length), generator=g),
    }


def decoder_parameters(model: ForwardModel) -> int:
    """Weights a sampling step reads: everything but the image encoder's trunk (its tokens are given)."""
    return sum(p.numel() for n, p in model.named_parameters() if not n.startswith("cond.vision."))


@torch.no_grad()
def roofline(model: ForwardModel, repeats: int = 5) -> dict:
    """Measured fp32 matmul throughput and memory bandwidth, and the batch-1 plan time they allow."""
    c = model.config
    d = c.hidden
    # 1. Matmul throughput at the prefix pass's shapes (positions x d @ d x 4d).
    prefix = model.cond.length + 1
    a, w = torch.randn(prefix, d), torch.randn(d, 4 * d)
    times = []
    for _ in range(repeats + 1):
        t0 = time.perf_counter()
        for _ in range(10):
            a @ w
        times.append((time.perf_counter() - t0) / 10)
    flops_per_s = 2 * prefix * d * 4 * d / median(times[1:])
    # 2. Bandwidth: a GEMV over as many weights as the decoder reads per code, and a plain sum.
    n = decoder_parameters(model)
    rows = n // d
    big, vec = torch.randn(rows, d), torch.randn(d)
    times = []
    for _ in range(repeats + 1):
        t0 = time.perf_counter()
        big @ vec
        times.append(time.perf_counter() - t0)
    gemv_bytes_per_s = big.numel() * 4 / median(times[1:])
    gig = torch.ones(256 * 1024 * 1024)  # 1 GiB of fp32, well beyond the caches
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        gig.sum()
        times.append(time.perf_counter() - t0)
    sum_bytes_per_s = gig.numel() * 4 / min(times)
    del big, gig
    # 3. The roofline of one batch-1 plan: the prefix is compute-bound, each later code reads the weights once.
    prefix_flops = 2 * n * prefix
    weight_bytes = 4 * n
    t = prefix_flops / flops_per_s + (c.code_length - 1) * weight_bytes / gemv_bytes_per_s
    return {
        "decoder_parameters": n,
        "prefix_positions": prefix,
        "prefix_gflop": prefix_flops / 1e9,
        "matmul_gflops_per_s": flops_per_s / 1e9,
        "gemv_gb_per_s": gemv_bytes_per_s / 1e9,
        "sum_gb_per_s": sum_bytes_per_s / 1e9,
        "weights_mb_per_code": weight_bytes / 1e6,
        "roofline_plan_ms_batch1": 1000 * t,
    }


@torch.no_grad()
def bench_sampling(preset: str, b: int, repeats: int) -> dict:
    model = build(preset).eval()
    batch = inputs(model, b)
    batch[IMAGE_FEATURES] = model.cond.image_tokens(batch.pop(keys.IMAGES))  # the loop alone: tokens given
    out = {
        "preset": preset,
        "batch": b,
        "decoder_parameters": decoder_parameters(model),
        "codes": model.config.code_length,
    }
    plans = {}
    times = {True: [], False: []}
    for _ in range(repeats + 1):  # interleaved repeats: both see the same machine load; the first is warm-up
        for use_cache in (True, False):
            t0 = time.perf_counter()
            plans[use_cache] = model.generate(batch, use_cache=use_cache)
            times[use_cache].append(time.perf_counter() - t0)
    kv, full = median(times[True][1:]), median(times[False][1:])
    c = model.config
    prefix = model.cond.length + 1
    positions_full = sum(prefix + i for i in range(c.code_length))  # what recomputation runs
    positions_kv = prefix + c.code_length - 1
    out.update(
        {
            "plan_ms_kv_cache": 1000 * kv,
            "plan_ms_full_recompute": 1000 * full,
            "full_over_kv": full / kv,
            "position_count_ratio": positions_full / positions_kv,
            "codes_per_s_kv_cache": b * c.code_length / kv,
            "codes_per_s_full_recompute": b * c.code_length / full,
            "same_plans": bool(torch.equal(plans[True], plans[False])),
        }
    )
    if b == 1:
        r = roofline(model)
        out["roofline"] = r
        out["kv_over_roofline"] = 1000 * kv / r["roofline_plan_ms_batch1"]
    return out


def bench_training(preset: str, b: int, steps: int, from_frames: bool) -> dict:
    model = build(preset).train()
    batch = inputs(model, b)
    if not from_frames:
        with torch.no_grad():
            batch[IMAGE_FEATURES] = model.cond.image_tokens(batch.pop(keys.IMAGES))
    opt = torch.optim.AdamW([p for p in model.parameters() if p.requires_grad], lr=1e-4)
    s = median(train_step_seconds(model, opt, batch, steps))
    return {
        "preset": preset,
        "batch": b,
        "input": "raw frames" if from_frames else "cached image tokens",
        "step_s_median": s,
        "train_samples_per_s": b / s,
    }


def main() -> None:
    result = {
        "machine": {"threads": torch.get_num_threads(), "cuda": torch.cuda.is_available()},
        "sampling": [
            bench_sampling("paper", 1, 5),
            bench_sampling("paper", 32, 1),
            bench_sampling("tiny", 1, 5),
            bench_sampling("tiny", 32, 3),
        ],
        "training": [
            bench_training("tiny", 32, 5, from_frames=False),
            bench_training("tiny", 32, 3, from_frames=True),
            bench_training("paper", 8, 3, from_frames=False),
        ],
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
