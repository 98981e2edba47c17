"""Track and video metrics on arrays: what the trivial baselines score on your data.

    python examples/score_metrics.py --tracks data/tracks/sim/metaworld/door-open_demo/demo_0.hdf5 \
        --video real.gif [--pred generated.gif] [--lpips_weights PATH]

Tracks (``amplify_wm.track_metrics``, paper Table 1, per coordinate on normalised (row, col)):
zero motion (every point stays where it starts) against the file's tracks, over all points and
over the moving points (``amplify_wm.moving_points``: most of a Meta-World grid is static
background, so all-point scores flatter any model). Video (``video_diffusion.psnr / ssim /
lpips_or_reason``, on the frames after the first, in [0, 1]): the first frame repeated against
the real frames, and ``--pred`` (a generated video of the same size, its first frame the given
one) when given. LPIPS needs torchvision's AlexNet weights on disk; without them it is reported
as unavailable with the file to place, never replaced by a number. Prints one JSON line.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch

from amplify_wm import moving_points, read_tracks, track_metrics
from amplify_wm.data.video import read_video
from amplify_wm.tracks.io import read_track_attrs
from video_diffusion import lpips_or_reason, psnr, ssim


def video_tensor(frames: np.ndarray) -> torch.Tensor:
    """(t H W 3) uint8 -> (1 t 3 H W) float in [0, 1], the layout the video metrics take."""
    return torch.from_numpy(frames).permute(0, 3, 1, 2)[None].float() / 255


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--tracks", required=True, help="a track file (<root>/<suite>/<task>_demo/demo_<i>.hdf5)")
    parser.add_argument("--view", default=None, help="camera in the track file (default: its first)")
    parser.add_argument(
        "--image_size",
        type=int,
        nargs=2,
        default=None,
        help="H W the tracks were made at (needed only for the authors' files: 128 128)",
    )
    parser.add_argument("--video", required=True, help="real frames: a .gif/.mp4/.webm/.avi video")
    parser.add_argument("--pred", default=None, help="a generated video to score against --video")
    parser.add_argument("--lpips_weights", default=None, help="alexnet-owt-7be5be79.pth (default: the torch hub cache)")
    args = parser.parse_args(argv)

    # 1. Tracks: (t h n 2) normalised (row, col), one window per start frame; zero motion repeats step 0.
    views = read_tracks(args.tracks, [args.view] if args.view else None, args.image_size)
    view = args.view or next(iter(views))
    true, _ = views[view]  # (t h n 2), vis (t h n)
    size = tuple(int(x) for x in read_track_attrs(args.tracks).get("image_size", args.image_size))  # (H W)
    zero = np.repeat(true[:, :1], true.shape[1], axis=1)  # (t h n 2)
    moving = moving_points(torch.from_numpy(true), size)  # (t h n) bool
    tracks = {
        "view": view,
        "windows": int(true.shape[0]),
        "moving_share": float(moving.float().mean()),
        "zero_motion_all": track_metrics(zero, true, size),
        "zero_motion_moving": track_metrics(zero, true, size, valid=moving) if moving.any() else None,
    }

    # 2. Video: the generated frames only (never the given first frame).
    frames, _ = read_video(args.video)  # (t H W 3) uint8
    real = video_tensor(frames)[:, 1:]  # (1 t-1 3 H W)
    candidates = {"first_frame_repeated": video_tensor(frames[:1]).expand_as(real)}
    if args.pred:
        pred, _ = read_video(args.pred)
        if pred.shape[1:] != frames.shape[1:]:
            parser.error(f"--pred frames are {pred.shape[1:3]}, --video frames {frames.shape[1:3]}: resize one first")
        n = min(len(pred), len(frames)) - 1
        candidates["pred"] = video_tensor(pred)[:, 1 : 1 + n]
        real_n = real[:, :n]
    lpips, reason = lpips_or_reason(args.lpips_weights)
    video = {"frames": int(frames.shape[0]), "size": list(frames.shape[1:3]), "lpips_unavailable": reason}
    for name, clip in candidates.items():
        target = real_n if name == "pred" else real
        video[name] = {
            "psnr": float(psnr(clip, target)[0]),
            "ssim": float(ssim(clip, target)[0]),
            "lpips": None if lpips is None else float(lpips(clip, target)[0]),
        }

    result = {"tracks": tracks, "video": video}
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
