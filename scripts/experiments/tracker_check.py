"""Score track files against the `sim` tracker's ground truth (``amplify_wm.tracks.scoring``):
each candidate tracker and zero motion, over all points and over the moving points only.

    python scripts/experiments/tracker_check.py --source libero --data data/libero_object_sim \
        --sim data/tracks/libero_object_sim --candidate opencv=data/tracks/libero_object_opencv \
        --out docs/benchmarks/libero_tracker_check.json [--tasks a,b,c]

Prints the report as JSON (and writes it to --out).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--source", default="metaworld", choices=["metaworld", "libero"])
    p.add_argument("--data", required=True, help="the demo files the tracks were made from")
    p.add_argument("--sim", required=True, help="the `sim` tracker's track folder (the reference)")
    p.add_argument("--candidate", action="append", default=[], help="name=track folder; repeatable")
    p.add_argument("--views", default=None, help="comma-separated cameras (default: all)")
    p.add_argument("--orientation", default="flip_vertical", help="LIBERO frames: as the tracks were made")
    p.add_argument("--tasks", default=None, help="comma-separated task names (default: every demo file)")
    p.add_argument("--out", default=None)
    args = p.parse_args()

    from amplify_wm.config import atomic_write_text
    from amplify_wm.data.sources import open_reader
    from amplify_wm.tracks.preprocess import TracksConfig
    from amplify_wm.tracks.scoring import tracker_report

    candidates = dict(c.split("=", 1) for c in args.candidate)
    cfg = TracksConfig(
        source=args.source,
        data=args.data,
        views=args.views.split(",") if args.views else None,
        orientation=args.orientation,
        tracker="opencv",
    )
    extra = {"orientation": cfg.orientation} if cfg.source == "libero" else {}
    reader = open_reader(
        cfg.source, cfg.data, views=cfg.views, tasks=args.tasks.split(",") if args.tasks else None, **extra
    )
    t0 = time.perf_counter()
    size = reader.frames(reader.refs()[0], reader.views[0], 0).shape[:2]  # one frame, not a whole episode
    report = tracker_report(reader, args.sim, candidates, size)
    report |= {
        "source": args.source,
        "data": args.data,
        "views": list(reader.views),
        "image_size": list(size),
        "seconds": round(time.perf_counter() - t0, 1),
    }
    text = json.dumps(report, indent=2)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(args.out, text)
    print(text)


if __name__ == "__main__":
    main()
