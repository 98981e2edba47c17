"""Video-branch speed on this machine, printed as JSON.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_video.py [--checkpoint runs/video/tiny] [--clips 4]

1. Sampling at batch 1, one clip at a time: DDPM with all 100 steps (AVDC's sampler) against
   DDIM with k steps (and each ``--ddim_eta``), on the same held-out clips with the same seeds, interleaved in one run:
   seconds per clip, the speed-up, and PSNR (generated frames against the real ones) of each,
   with the PSNR change DDIM - DDPM. Without ``--checkpoint`` the model is the tiny preset at its
   seeded random initialisation: the timings hold, the PSNR change then means nothing (the
   JSON says ``"weights": "random"``).
2. Training samples/s (forward + backward + Adam step, batch ``--batch``) on real clips of the
   tiny preset's data, end to end through the data pipeline's items.
3. Peak resident memory.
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

from amplify_wm.config import build_config, load_config  # noqa: E402
from amplify_wm.data.dataset import DataConfig  # noqa: E402
from amplify_wm.models.encoders import TextEncoderConfig  # noqa: E402
from amplify_wm.models.forward import CODES  # noqa: E402
from amplify_wm.models.tokenizer import load_tokenizer  # noqa: E402
from amplify_wm.training.trainer import default_collate  # noqa: E402
from video_diffusion.data import make_clips  # noqa: E402
from video_diffusion.metrics import psnr  # noqa: E402
from video_diffusion.model import TEXT_MASK, TEXT_TOKENS, VIDEO, VideoDiffusion  # noqa: E402
from video_diffusion.pipeline import load_video_model  # noqa: E402
from video_diffusion.text import TextTokenCache  # noqa: E402
from video_diffusion.train import TrainVideoConfig, resolve_model_config  # noqa: E402


def median(xs):
    return sorted(xs)[len(xs) // 2]


def build(checkpoint: str | None):
    """(model, data config, text config, tokenizer, weights label)."""
    cfg = load_config(TrainVideoConfig, ROOT / "configs/video/tiny.yaml")
    if checkpoint:
        model, meta, _ = load_video_model(checkpoint)
        tok, _ = load_tokenizer(model.config.tokenizer_path, model.config.tokenizer_fingerprint)
        return (
            model,
            build_config(DataConfig, meta["data"]),
            build_config(TextEncoderConfig, meta["text"]),
            tok,
            "trained",
        )
    tok = load_tokenizer(cfg.tokenizer)
    text = TextTokenCache(cfg.text, cfg.cache_dir)
    torch.manual_seed(0)
    model = VideoDiffusion(resolve_model_config(cfg, text.dim, tok))
    model.set_code_table(tok[0].code_table())
    return model.eval(), cfg.data, cfg.text, tok[0], "random"


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    parser.add_argument("--checkpoint", default=None)
    parser.add_argument("--clips", type=int, default=4)
    parser.add_argument("--ddim_steps", type=int, nargs="+", default=[10, 25])
    parser.add_argument("--guidance", type=float, default=1.0)  # 1 = one UNet pass per step
    parser.add_argument("--ddim_eta", type=float, nargs="+", default=[0.0])  # DDIM's stochasticity, each beside DDPM
    parser.add_argument("--batch", type=int, default=8)
    parser.add_argument("--train_steps", type=int, default=6)
    parser.add_argument("--cache_dir", default="runs/cache")
    return parser.parse_args()


def sampling(args: argparse.Namespace, model, val, picks: list[int]) -> dict:
    """DDPM-100 vs DDIM-k, interleaved per clip, the same seed per clip: seconds per clip and PSNR."""
    c = model.config
    samplers = [("ddpm", c.train_timesteps, 0.0)] + [("ddim", k, eta) for k in args.ddim_steps for eta in args.ddim_eta]
    key = {(s, k, eta): f"{s}_{k}" + (f"_eta{eta:g}" if eta else "") for s, k, eta in samplers}
    seconds = {name: [] for name in key.values()}
    scores = {name: [] for name in key.values()}
    for n, i in enumerate(picks):
        batch = default_collate([val[i]])
        cond = {TEXT_TOKENS: batch[TEXT_TOKENS], TEXT_MASK: batch[TEXT_MASK], CODES: batch[CODES]}
        target = (batch[VIDEO][:, 1:] + 1) / 2
        for sampler, k, eta in samplers:
            t0 = time.perf_counter()
            out = model.sample(
                cond, batch[VIDEO][:, 0], sampler, k, args.guidance, torch.Generator().manual_seed(n), eta=eta
            )
            seconds[key[sampler, k, eta]].append(time.perf_counter() - t0)
            scores[key[sampler, k, eta]].append(float(psnr((out + 1) / 2, target)[0]))
    ddpm = f"ddpm_{c.train_timesteps}"
    result = {}
    for name in seconds:
        result[name] = {"seconds_per_clip": median(seconds[name]), "psnr": sum(scores[name]) / len(scores[name])}
        if name != ddpm:
            result[name]["speedup_vs_ddpm"] = median(seconds[ddpm]) / median(seconds[name])
            result[name]["psnr_change_vs_ddpm_db"] = result[name]["psnr"] - result[ddpm]["psnr"]
    return result


def training(args: argparse.Namespace, model, train) -> dict:
    """Training throughput on real clips (items read and preprocessed in the loop)."""
    model.train()
    opt = torch.optim.Adam(model.parameters(), lr=1e-4)
    times = []
    g = torch.Generator().manual_seed(0)
    for _ in range(args.train_steps):
        idx = torch.randint(0, len(train), (args.batch,), generator=g).tolist()
        t0 = time.perf_counter()
        batch = default_collate([train[j] for j in idx])
        loss, _ = model(batch)
        loss.backward()
        opt.step()
        opt.zero_grad(set_to_none=True)
        times.append(time.perf_counter() - t0)
    step_s = median(times[1:] if len(times) > 1 else times)  # the first step pays for allocation
    return {"batch": args.batch, "seconds_per_step": step_s, "samples_per_s": args.batch / step_s}


def main() -> None:
    args = parse_args()
    torch.set_num_threads(1)
    model, data, text_cfg, tokenizer, weights = build(args.checkpoint)
    c = model.config
    text = TextTokenCache(text_cfg, args.cache_dir)
    val = make_clips(data, "val", c, text, args.cache_dir, tokenizer)
    picks = torch.linspace(0, len(val) - 1, args.clips).round().long().tolist()
    # 1. Sampling: DDPM-100 vs DDIM-k.
    sampled = sampling(args, model, val, picks)
    # 2. Training throughput on real clips.
    trained = training(args, model, make_clips(data, "train", c, text, args.cache_dir, tokenizer))
    # 3. The JSON, with peak memory.
    result = {
        "weights": weights,
        "checkpoint": args.checkpoint,
        "threads": torch.get_num_threads(),
        "image_size": list(c.image_size),
        "frames_generated": c.future_frames,
        "parameters": sum(p.numel() for p in model.parameters()),
        "clips": len(picks),
        "guidance": args.guidance,
        "sampling_batch1": sampled,
        "training": trained,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
