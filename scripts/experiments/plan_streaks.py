"""Where the straight streaks of the forward model's plan GIF come from: on the held-out windows, the
share of per-step displacements at the edge of the tokenizer's local window (|dy| or |dx| = its
radius, e.g. 7 px of a 15 x 15 window), of points that run at the edge for many steps in a row, and
of points that repeat one non-zero displacement for many steps in a row (a straight line), for the
true tracks, the tokenizer's decoding of the true codes, and the forward model's greedy and sampled
plans, on every point and on the moving points. ``--decodes`` adds the true codes and the greedy
plans decoded other ways (``amplify_wm.tracks.DECODINGS``) as ``<source>_<decode>``.
    .venv/bin/python scripts/experiments/plan_streaks.py --checkpoint runs/main/forward \
        --out docs/benchmarks/main_job_plan_streaks.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch
from torch.utils.data import default_collate

from amplify_wm.commands.forward import EvalForwardConfig, _eval_models
from amplify_wm.data import keys
from amplify_wm.data.inputs import CODES, make_inputs
from amplify_wm.tracks.classes import DECODINGS
from amplify_wm.training.trainer import to_device

RUN = 8  # steps in a row at the window's edge, in one direction, that draw as a straight streak


def edge_stats(tracks: torch.Tensor, image_size, radius: int, moving: torch.Tensor) -> dict:
    """tracks (b v t n 2) normalised; moving (b v n) bool -> edge shares over all and moving points."""
    scale = torch.tensor([(image_size[0] - 1) / 2, (image_size[1] - 1) / 2], device=tracks.device)
    step = (tracks[:, :, 1:] - tracks[:, :, :-1]) * scale  # (b v t-1 n 2) pixels
    at_edge = step.abs().round().amax(-1) >= radius  # (b v t-1 n)
    vertical = (step[..., 0].abs().round() >= radius) & (step[..., 1].abs().round() < radius)
    run = torch.zeros_like(at_edge[:, :, 0], dtype=torch.long)
    best = torch.zeros_like(run)
    sign = torch.sign(step.round())
    for t in range(at_edge.shape[2]):
        same = at_edge[:, :, t] & (t == 0 or (sign[:, :, t] == sign[:, :, t - 1]).all(-1))
        run = torch.where(same, run + 1, at_edge[:, :, t].long())
        best = torch.maximum(best, run)
    streak = best >= RUN  # (b v n)
    # The same non-zero displacement step after step: a straight line however long the steps are.
    rounded = step.round()
    same_step = (rounded[:, :, 1:] == rounded[:, :, :-1]).all(-1) & (rounded[:, :, 1:].abs().amax(-1) > 0)
    run = torch.zeros_like(same_step[:, :, 0], dtype=torch.long)
    longest = torch.zeros_like(run)
    for t in range(same_step.shape[2]):
        run = torch.where(same_step[:, :, t], run + 1, torch.zeros_like(run))
        longest = torch.maximum(longest, run)
    straight = longest + 1 >= RUN  # (b v n): RUN equal non-zero steps in a row
    out = {}
    for name, mask in (("all_points", torch.ones_like(moving)), ("moving_points", moving)):
        m = mask.unsqueeze(2).expand_as(at_edge)
        out[name] = {
            "edge_step_share": float(at_edge[m].float().mean()),
            "vertical_edge_step_share": float(vertical[m].float().mean()),
            "edge_streak_point_share": float(streak[mask].float().mean()),
            "straight_run_point_share": float(straight[mask].float().mean()),
            "points": int(mask.sum()),
        }
    return out


@torch.no_grad()
def main(argv=None) -> dict:
    p = argparse.ArgumentParser()
    p.add_argument("--checkpoint", default="runs/main/forward")
    p.add_argument("--split", default="val")
    p.add_argument("--cache_dir", default="runs/main/cache")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--decodes", default="argmax", help="comma-separated decodings of the codes and greedy plans")
    p.add_argument("--out", type=Path, required=True)
    a = p.parse_args(argv)
    decodes = a.decodes.split(",")
    for d in decodes:
        if d not in DECODINGS:
            p.error(f"--decodes: {d!r} is not one of {', '.join(DECODINGS)}")
    cfg = EvalForwardConfig(checkpoint=a.checkpoint, baseline=None, split=a.split, cache_dir=a.cache_dir, gif=False)
    model, tokenizer, _, model_dir, data, text_cfg, device = _eval_models(cfg)
    inputs = make_inputs(model, data, cfg.split, text_cfg, cfg.cache_dir, tokenizer)
    radius, size = tokenizer.config.window // 2, tuple(data.image_size)
    gen = torch.Generator(device=device).manual_seed(a.seed)
    suffix = {d: "" if d == "argmax" else "_" + d for d in decodes}
    sources = {"true_tracks": [], "plan_sampled": []}
    moving_all = []
    for start in range(0, len(inputs), 32):
        batch = to_device(default_collate([inputs[j] for j in range(start, min(start + 32, len(inputs)))]), device)
        tracks = batch[keys.TRACKS]
        first = tracks[:, :, 0]
        moved = (tracks - tracks[:, :, :1]).mul(torch.tensor([(size[0] - 1) / 2, (size[1] - 1) / 2])).norm(dim=-1)
        moving_all.append(moved.amax(2) > 1.0)  # (b v n): moves more than a pixel in the window
        sources["true_tracks"].append(tracks)
        greedy = model.generate(batch)
        for source, codes in (("tokenizer_true_codes", batch[CODES]), ("plan_greedy", greedy)):
            for d, points in tokenizer.decode_each(codes, first, decodes).items():
                sources.setdefault(source + suffix[d], []).append(points)
        sources["plan_sampled"].append(
            tokenizer.decode(model.generate(batch, temperature=1.0, generator=gen), first, "argmax")
        )
    moving = torch.cat(moving_all)
    result = {
        "command": f"python scripts/experiments/plan_streaks.py --checkpoint {a.checkpoint} --decodes {a.decodes}",
        "checkpoint": str(model_dir),
        "split": a.split,
        "windows": len(inputs),
        "window_radius_px": radius,
        "streak_steps": RUN,
        "sources": {name: edge_stats(torch.cat(t), size, radius, moving) for name, t in sources.items()},
    }
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps(result["sources"], indent=1))
    return result


if __name__ == "__main__":
    main()
