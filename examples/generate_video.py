"""Generate a video from a first frame and an instruction with the motion-conditioned video model.

    python examples/generate_video.py --video runs/main/video/motion --forward runs/main/forward \
        --image first.png --prompt "open the door" --out clip.gif --segments 2

``VideoPipeline`` in memory: the forward model plans motion codes from the frame and the
instruction, the video model renders the next frames conditioned on the instruction and the codes,
and each further segment re-plans from the last generated frame (a text-only video model needs no
``--forward``). The frames are written as a GIF and read back to show what the file holds. Prints
one JSON line: the file, its frame count and size, and the plans' codes.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch
from PIL import Image

from amplify_wm.data.video import read_video
from amplify_wm.tracks.viz import write_video
from video_diffusion import VideoPipeline
from video_diffusion.data import resize_uint8


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--video", required=True, help="video model: run folder or model dir (amplify-wm train video)")
    parser.add_argument("--forward", default=None, help="forward model planning the codes (motion-conditioned models)")
    parser.add_argument("--image", required=True, help="the first frame: RGB at the training frames' size")
    parser.add_argument("--prompt", required=True)
    parser.add_argument("--out", default="clip.gif", help=".gif or .mp4")
    parser.add_argument("--segments", type=int, default=1)
    parser.add_argument("--steps", type=int, default=10, help="DDIM denoising steps")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--scale", type=int, default=2, help="pixel upscaling of the written frames")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--cache_dir", default="runs/cache", help="text states and embeddings are cached here")
    args = parser.parse_args(argv)

    # 1. The pipeline, then one call: frames and plans in memory.
    pipe = VideoPipeline.from_pretrained(args.video, forward=args.forward, cache_dir=args.cache_dir, device=args.device)
    image = np.asarray(Image.open(args.image).convert("RGB"))
    out = pipe(
        image,
        args.prompt,
        num_inference_steps=args.steps,
        segments=args.segments,
        generator=torch.Generator().manual_seed(args.seed),
    )

    # 2. Write (atomically), then read the file back: the given first frame, then every segment's frames.
    h, w = (args.scale * n for n in out.frames.shape[1:3])
    path = write_video(np.stack([resize_uint8(f, (h, w)) for f in out.frames]), args.out, fps=4.0)
    frames, _ = read_video(path)  # (t H W 3) uint8
    result = {
        "out": str(path),
        "frames": int(frames.shape[0]),
        "size": list(frames.shape[1:3]),
        "segments": args.segments,
        "codes": [p.tolist() for p in out.plans],  # one plan per segment (empty for a text-only model)
    }
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
