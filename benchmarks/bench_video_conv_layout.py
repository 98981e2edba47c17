"""The (2+1)-D UNet's convolutions on a CPU: frames folded into the batch against 3-D calls, as JSON.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_video_conv_layout.py \
        [--config configs/video/experiments64.yaml] [--steps 3] [--batch 8] [--threads 1]

Every 3 x 3 convolution of AVDC's UNet (``video_diffusion/unet.py``) is a spatial Conv2d on each
frame followed by a Conv1d over each pixel's frames. Written that way (``folded``, the GPU's form),
each one folds frames (then pixels) into the batch: two copies of the activations per convolution.
On a CPU the UNet instead runs the same weights on the (b c f h w) tensor (``unet.as_3d``): the
spatial one as a 1 x 3 x 3 Conv3d and the temporal one as a 3 x 1 Conv2d on the (b c f (h w)) view
(``view``). ``conv3d`` is the earlier CPU form, whose temporal one was a 3 x 1 x 1 Conv3d. This
measures the three on the preset's text-only UNet (no tokenizer or data needed) and random clips of
its shapes (speed depends on the shapes, not the pixels):

1. training steps (forward + backward + AdamW), the layouts interleaved A B C A B C on the same
   batches from copies of the same initial weights; the median seconds of each, and the ratios;
2. forward passes without gradients (the sampler's work), interleaved the same way;
3. that all compute the same thing: the loss and the gradient on one batch, the same noise;
4. peak resident memory.
"""

from __future__ import annotations

import argparse
import copy
import json
import resource
import sys
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_video_precision import gradient, median, run_header, synthetic_batches, text_only  # noqa: E402

import video_diffusion.unet as unet  # noqa: E402
from amplify_wm.config import load_config  # noqa: E402
from video_diffusion.train import TrainVideoConfig, build_video_model  # noqa: E402


def _temporal_conv3d(self, x: torch.Tensor) -> torch.Tensor:
    """The earlier CPU form of the temporal convolution: a 3 x 1 x 1 Conv3d over (f h w)."""
    return torch.nn.functional.conv3d(x, self.conv.weight[..., None, None], self.conv.bias, padding=(1, 0, 0))


_ON_VIEW = unet.Temporal.on_view
_CPU = lambda x: x.device.type == "cpu"  # noqa: E731
LAYOUTS = {  # layout -> (as_3d, the temporal convolution's unfolded form)
    "folded": (lambda x: False, _ON_VIEW),
    "conv3d": (_CPU, _temporal_conv3d),
    "view": (_CPU, _ON_VIEW),
}


def use(layout: str) -> None:
    unet.as_3d, unet.Temporal.on_view = LAYOUTS[layout]


def timed(layout: str, fn) -> float:
    use(layout)
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def loss_and_gradient(model, batch, layout: str) -> tuple[float, torch.Tensor]:
    use(layout)
    return gradient(model, batch, seed=1)


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    parser.add_argument("--config", default="configs/video/experiments64.yaml")
    parser.add_argument("--steps", type=int, default=3)  # timed steps per layout (after one warm-up each)
    parser.add_argument("--batch", type=int, default=8)
    parser.add_argument("--threads", type=int, default=1)
    return parser.parse_args()


def numerics(model, batch) -> dict:
    """The loss and the gradient of every layout on one batch, the same noise, against the folded one."""
    loss_f, grad_f = loss_and_gradient(model, batch, "folded")
    out = {"loss_folded": loss_f}
    for k in LAYOUTS:
        if k != "folded":
            loss_k, grad_k = loss_and_gradient(model, batch, k)
            out[f"loss_{k}"] = loss_k
            out[f"loss_abs_difference_{k}"] = abs(loss_k - loss_f)
            out[f"gradient_relative_difference_{k}"] = float((grad_k - grad_f).norm() / grad_f.norm())
    return out


def interleaved_steps(models: dict, batches: list[dict], lr: float) -> dict[str, list[float]]:
    """Seconds per training step of each layout, A B A B (the first of each not counted)."""
    opts = {k: torch.optim.AdamW(m.parameters(), lr=lr) for k, m in models.items()}
    train_s = {k: [] for k in LAYOUTS}
    for i, batch in enumerate(batches):
        for k in LAYOUTS:

            def step(m=models[k], opt=opts[k], batch=batch, seed=100 + i):
                torch.manual_seed(seed)
                loss, _ = m(batch)
                loss.backward()
                opt.step()
                opt.zero_grad(set_to_none=True)

            dt = timed(k, step)
            if i:  # the first of each pays for allocation
                train_s[k].append(dt)
    return train_s


def interleaved_forwards(models: dict, batches: list[dict]) -> dict[str, list[float]]:
    """Seconds per forward pass without gradients of each layout, interleaved the same way."""
    forward_s = {k: [] for k in LAYOUTS}
    with torch.no_grad():
        for i, batch in enumerate(batches):
            for k in LAYOUTS:
                torch.manual_seed(200 + i)
                dt = timed(k, lambda m=models[k], batch=batch: m(batch))
                if i:
                    forward_s[k].append(dt)
    return forward_s


def main() -> None:
    args = parse_args()
    torch.set_num_threads(args.threads)
    cfg = text_only(load_config(TrainVideoConfig, ROOT / args.config))
    cfg, model, _, _ = build_video_model(cfg)
    batches = synthetic_batches(cfg.model, args.batch, args.steps + 1)
    model.train()
    # 3. The same computation (first, on the untrained weights).
    same = numerics(model, batches[0])
    # 1. Training steps, interleaved, from the same initial weights.
    models = {k: model if i == 0 else copy.deepcopy(model) for i, k in enumerate(LAYOUTS)}
    train_s = interleaved_steps(models, batches, cfg.train.lr)
    # 2. Forward passes without gradients, interleaved.
    forward_s = interleaved_forwards(models, batches)
    use("view")  # the CPU's form again
    # 4. The JSON.
    train = {k: median(v) for k, v in train_s.items()}
    fwd = {k: median(v) for k, v in forward_s.items()}
    result = {
        **run_header(args, cfg.model, model, "synthetic (random clips, text-only model)"),
        "train_step_seconds": train,
        "train_step_all_seconds": train_s,
        "train_speedup_conv3d_over_folded": train["folded"] / train["conv3d"],
        "train_speedup_view_over_folded": train["folded"] / train["view"],
        "train_speedup_view_over_conv3d": train["conv3d"] / train["view"],
        "forward_seconds": fwd,
        "forward_all_seconds": forward_s,
        "forward_speedup_view_over_folded": fwd["folded"] / fwd["view"],
        "forward_speedup_view_over_conv3d": fwd["conv3d"] / fwd["view"],
        "numerics_one_batch": same,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
