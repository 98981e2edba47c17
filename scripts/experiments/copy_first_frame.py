"""The copy-the-first-frame row for an `eval video` JSON that lacks it.

Scores the first frame, repeated, against the real frames of the very clips `eval video` chose for
that model (same data, split, starts and max_clips), and prints it beside the recorded text-only
row. Newer evaluations report this row themselves (`copy_first_frame`).

    .venv/bin/python scripts/experiments/copy_first_frame.py --checkpoint runs/video/tiny --max_clips 110
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from amplify_wm.config import build_config
from amplify_wm.data import keys
from amplify_wm.data.dataset import DataConfig, WindowDataset
from amplify_wm.pretrained import read_model_config
from video_diffusion.data import VideoClips
from video_diffusion.evaluate import select_clips
from video_diffusion.metrics import psnr, ssim
from video_diffusion.model import VIDEO


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", default="runs/video/tiny")
    ap.add_argument("--split", default="val")
    ap.add_argument("--max_clips", type=int, default=110)
    args = ap.parse_args()
    meta = read_model_config(Path(args.checkpoint) / "model")
    data, cfg = build_config(DataConfig, meta["data"]), meta["config"]
    instructions = set(WindowDataset(data, args.split, fields=(keys.INSTRUCTION,)).instructions)
    text = {t: torch.zeros(1, 1) for t in instructions}  # frames only: any text states will do
    clips = VideoClips(
        data, args.split, tuple(cfg["image_size"]), cfg["future_frames"], text, 1, clip=cfg.get("clip", "window")
    )
    scores = {"psnr": [], "ssim": []}
    for i in select_clips(clips, [0], args.max_clips):
        frames = (clips[i][VIDEO] + 1) / 2  # (1+f 3 h w) in [0, 1]
        target, copy = frames[1:][None], frames[:1].expand_as(frames[1:])[None]
        scores["psnr"] += psnr(copy, target).tolist()
        scores["ssim"] += ssim(copy, target).tolist()
    out = {"checkpoint": args.checkpoint, "clips": len(scores["psnr"])}
    for k, v in scores.items():
        out[f"copy_{k}"], out[f"copy_{k}_sem"] = float(np.mean(v)), float(np.std(v, ddof=1) / np.sqrt(len(v)))
    recorded = Path(args.checkpoint) / f"eval_video_{args.split}.json"
    if recorded.is_file():
        ev = json.loads(recorded.read_text())
        out.update(
            recorded_clips=ev["clips"],
            text_only_psnr=ev.get("text_only", {}).get("psnr"),
            text_only_ssim=ev.get("text_only", {}).get("ssim"),
        )
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
