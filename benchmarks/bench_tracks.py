"""Benchmark (JSON): episodes/s of Meta-World generation with rendering, frames/s of every
tracker on the full 400-point, 16-step re-seeded grid, and the tracker accuracy table
(``track_metrics`` against the ``sim`` ground truth on held-out episodes, plus zero motion).

    .venv/bin/python benchmarks/bench_tracks.py [--episodes 2] [--tasks door-open,hammer,...]

Held-out: the episodes are recorded with seed base 7 (the datasets use seed base 0), so none
of them is in a generated training set. Peak RSS of this process and its workers is reported.
"""

from __future__ import annotations

import argparse
import json
import resource
import tempfile
import time
from pathlib import Path

from amplify_wm.sim.record import MetaWorldDataConfig, generate_dataset


def _peak_rss_mb() -> dict:
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    return {"self": round(own, 1), "largest_worker": round(children, 1)}


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=2)
    p.add_argument("--tasks", default="door-open,button-press,hammer,assembly,faucet-open,shelf-place")
    p.add_argument("--cameras", default="corner")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--cotracker-checkpoint", default=None)
    return p.parse_args()


def generation(args: argparse.Namespace, cfg: MetaWorldDataConfig) -> dict:
    """Generation with rendering (RGB + depth + segmentation per camera and frame)."""
    gen = generate_dataset(cfg)
    return {
        "episodes": gen["episodes_recorded"],
        "seconds": round(gen["seconds"], 2),
        "episodes_per_second": round(gen["episodes_per_second"], 3),
        "expert_success_rate": gen["expert_success_rate"],
        "workers": args.workers,
        "cameras": cfg.cameras,
    }


def tracker_speed(reader, variants: dict, image_size) -> dict:
    """One process, the whole dataset: frames/s of each tracker on the 400-point 16-step grid."""
    from amplify_wm.config import load_config
    from amplify_wm.tracks.base import TrackerUnavailable
    from amplify_wm.tracks.grid import grid_points, unnormalise
    from amplify_wm.tracks.preprocess import TracksConfig, make_tracker

    episodes = [reader.load(ref, with_sim=True) for ref in reader.refs()]
    queries = unnormalise(grid_points(20), image_size)
    speed = {}
    for name, overrides in variants.items():
        try:
            tracker = make_tracker(load_config(TracksConfig, overrides=overrides))
        except TrackerUnavailable as err:
            speed[name] = {"unavailable": str(err)}
            continue
        frames, t0 = 0, time.perf_counter()
        for ep in episodes:
            for view in reader.views:
                tracker.track(ep, view, queries, 16)
                frames += len(ep["images"][view])
        dt = time.perf_counter() - t0
        speed[name] = {"frames": frames, "seconds": round(dt, 3), "frames_per_second": round(frames / dt, 1)}
    return speed


def accuracy(args, reader, variants: dict, speed: dict, tmp: Path, cfg: MetaWorldDataConfig) -> dict:
    """Each tracker against sim, through the real preprocessing path (files on disk, all workers)."""
    from amplify_wm.config import load_config
    from amplify_wm.tracks.preprocess import TracksConfig, run_tracks
    from amplify_wm.tracks.scoring import tracker_report

    roots = {}
    for name, overrides in variants.items():
        if name == "cotracker" and "unavailable" in speed[name]:
            continue
        out = str(tmp / name)
        overrides = {**overrides, "data": cfg.out_dir, "out_dir": out, "workers": args.workers}
        run_tracks(load_config(TracksConfig, overrides=overrides))
        roots[name] = out
    return tracker_report(reader, roots["sim"], {k: v for k, v in roots.items() if k != "sim"}, cfg.image_size)


def main() -> None:
    from amplify_wm.data.metaworld import MetaWorldReader

    args = parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_tracks_"))
    cfg = MetaWorldDataConfig(
        out_dir=str(tmp / "data"),
        tasks=args.tasks.split(","),
        episodes=args.episodes,
        cameras=args.cameras.split(","),
        seed=7,
        workers=args.workers,
    )
    # 1. Generation with rendering.
    result = {"generation": generation(args, cfg)}
    # 2. Tracker speed.
    reader = MetaWorldReader(tmp / "data")
    variants = {
        "sim": {"tracker": "sim"},
        "opencv_dis": {"tracker": "opencv", "opencv.method": "dis"},
        "opencv_lk": {"tracker": "opencv", "opencv.method": "lk"},
    }
    if args.cotracker_checkpoint:
        variants["cotracker"] = {"tracker": "cotracker", "cotracker.checkpoint": args.cotracker_checkpoint}
    result["tracker_speed_single_process"] = tracker_speed(reader, variants, cfg.image_size)
    # 3. Accuracy against sim.
    result["accuracy_vs_sim"] = accuracy(args, reader, variants, result["tracker_speed_single_process"], tmp, cfg)
    result["peak_rss_mb"] = _peak_rss_mb()
    result["scratch_dir"] = str(tmp)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
