"""Forward-model speed on this machine, printed as JSON.

    .venv/bin/python benchmarks/bench_forward.py

1. Time to sample one 15-code motion plan (batch 1, greedy) at the `paper` and `tiny` presets,
   with the KV cache and with full recomputation (the reference), in the same run; the ratio
   and tokens/s. The image tokens come from the frozen ResNet-18 in both (counted once per plan).
2. Training samples/s (forward + backward + AdamW step) on cached frozen image tokens (the
   training path when the encoder is frozen) and, for `tiny`, end to end from raw frames.
3. Peak resident memory.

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

from amplify_wm.config import load_config  # noqa: E402
from amplify_wm.data import keys  # noqa: E402
from amplify_wm.forward import CODES, IMAGE_FEATURES, TEXT_EMB, ForwardModel  # noqa: E402
from amplify_wm.stages.forward import TrainForwardConfig  # noqa: E402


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
        keys.IMAGES: torch.randint(0, 256, (b, c.cond.num_views, *c.cond.image_size, 3), dtype=torch.uint8, generator=g),
        TEXT_EMB: torch.randn(b, c.cond.text_dim, generator=g),
        CODES: torch.randint(0, c.codebook_size, (b, c.code_length), generator=g),
    }


@torch.no_grad()
def bench_sampling(preset: str, repeats: int) -> dict:
    model = build(preset).eval()
    batch = inputs(model, 1)
    out = {"preset": preset, "parameters": sum(p.numel() for p in model.parameters()),
           "paper_parameters": 70_000_000 if preset == "paper" else None, "codes": model.config.code_length}  # fmt: skip
    plans = {}
    times = {True: [], False: []}
    for _ in range(repeats + 1):  # interleaved repeats: both see the same machine load; the first is warm-up
        for use_cache in (True, False):
            t0 = time.perf_counter()
            plans[use_cache] = model.generate(batch, use_cache=use_cache)
            times[use_cache].append(time.perf_counter() - t0)
    kv, full = median(times[True][1:]), median(times[False][1:])
    # The image encoder runs once per plan in both; time it alone to show the decoder's share.
    t0 = time.perf_counter()
    model.cond.image_tokens(batch[keys.IMAGES])
    enc = time.perf_counter() - t0
    out.update({
        "plan_ms_kv_cache": 1000 * kv,
        "plan_ms_full_recompute": 1000 * full,
        "full_over_kv": full / kv,
        "tokens_per_s_kv_cache": model.config.code_length / kv,
        "tokens_per_s_full_recompute": model.config.code_length / full,
        "image_encoder_ms": 1000 * enc,
        "decoder_only_full_over_kv": (full - enc) / max(kv - enc, 1e-9),
        "same_plan": bool(torch.equal(plans[True], plans[False])),
    })
    return out


def bench_training(preset: str, b: int, steps: int, from_frames: bool) -> dict:
    model = build(preset).train()
    batch = inputs(model, b)
    if not from_frames:
        with torch.no_grad():
            batch[IMAGE_FEATURES] = model.cond.image_tokens(batch.pop(keys.IMAGES))
    opt = torch.optim.AdamW([p for p in model.parameters() if p.requires_grad], lr=1e-4)
    times = []
    for i in range(steps + 1):
        t0 = time.perf_counter()
        loss, _ = model(batch)
        loss.backward()
        opt.step()
        opt.zero_grad(set_to_none=True)
        if i:
            times.append(time.perf_counter() - t0)
    s = median(times)
    return {"preset": preset, "batch": b, "input": "raw frames" if from_frames else "cached image tokens",
            "step_s_median": s, "train_samples_per_s": b / s}  # fmt: skip


def main() -> None:
    result = {
        "machine": {"threads": torch.get_num_threads(), "cuda": torch.cuda.is_available()},
        "sampling": [bench_sampling("paper", 5), bench_sampling("tiny", 5)],
        "training": [bench_training("tiny", 32, 5, from_frames=False), bench_training("tiny", 32, 3, from_frames=True),
                     bench_training("paper", 8, 3, from_frames=False)],  # fmt: skip
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
