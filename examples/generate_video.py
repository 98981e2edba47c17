"""Generate a video from a first frame and an instruction with the motion-conditioned video model.

    python examples/generate_video.py --video runs/video/tiny --forward runs/forward/experiments \
        --image first.png --prompt "open the door" --out clip.gif --segments 2

The forward model plans motion codes from the frame and the instruction; the video model renders
the next frames conditioned on the instruction and the codes; each further segment re-plans from
the last generated frame. This is ``amplify-wm generate`` as a library call (a text-only video
model needs no ``--forward``). The written file is read back to show what it holds. Prints one
JSON line: the file, its frame count and size, and the plans' codes.
"""

from __future__ import annotations

import argparse
import json

from amplify_wm.data.video import read_video
from video_diffusion import GenerateConfig, generate


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--video", required=True, help="video model: run folder or model dir (amplify-wm train video)")
    parser.add_argument("--forward", default=None, help="forward model planning the codes (motion-conditioned models)")
    parser.add_argument("--image", required=True, help="the first frame: RGB at the training frames' size")
    parser.add_argument("--prompt", required=True)
    parser.add_argument("--out", default="clip.gif", help=".gif or .mp4")
    parser.add_argument("--segments", type=int, default=1)
    parser.add_argument("--steps", type=int, default=10, help="DDIM denoising steps")
    parser.add_argument("--tracks", action="store_true", help="draw each plan beside the video")
    parser.add_argument("--cache_dir", default="runs/cache", help="text states and embeddings are cached here")
    parser.add_argument("--device", default="auto")
    args = parser.parse_args(argv)

    # 1. Generate and write (atomically) with the command's own function.
    cfg = GenerateConfig(checkpoint=args.video, forward=args.forward, image=args.image, prompt=args.prompt,
                         out=args.out, segments=args.segments, sampler="ddim", steps=args.steps,
                         tracks=args.tracks, cache_dir=args.cache_dir, device=args.device)  # fmt: skip
    info = generate(cfg)

    # 2. Read the file back: the given first frame, then the generated frames of every segment.
    frames, _ = read_video(info["out"])  # (t H W 3) uint8
    result = {
        "out": info["out"],
        "frames": int(frames.shape[0]),
        "size": list(frames.shape[1:3]),
        "segments": info["segments"],
        "codes": info["codes"],  # one plan per segment (empty for a text-only model)
    }
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
