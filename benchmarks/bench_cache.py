"""Building the frozen-encoder image-token cache with 1 vs 2 processes, in the same run.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_cache.py [--tasks door-open hammer ...]

Every arm encodes the same windows (the main job's Meta-World demos, `corner`, frozen randomly
initialised ResNet-18 at 224 px, the forward model's cache) into a fresh cache folder through
``amplify_wm.data.cache.build_sharded_cache``, launched with ``torchrun``:

- 1 process x 1 thread, 2 processes x 1 thread each (every rank encodes half), and 1 process x
  2 threads (what one process gets from both cores);

and checks that the 2-process cache equals the 1-process one. Prints JSON: wall time of the
whole launch and of the build itself, the speed-up, peak RSS per process.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def worker(args) -> None:
    """One rank: encode its share of the windows into ``args.out``/cache.h5."""
    import numpy as np
    import torch

    from amplify_wm.data import keys
    from amplify_wm.data.cache import build_sharded_cache
    from amplify_wm.data.dataset import DataConfig, WindowDataset
    from amplify_wm.models.forward import IMAGE_FEATURES, Conditioning, ConditioningConfig

    torch.manual_seed(0)  # the same encoder weights in every arm and rank
    cond = Conditioning(ConditioningConfig(vision_weights="none"), hidden=128).eval()
    data = DataConfig(data=args.data, tracks=args.tracks, views=["corner"], tasks=args.tasks, val_fraction=0.0)
    windows = WindowDataset(data, "all", fields=(keys.IMAGES,))
    t0 = time.perf_counter()
    build_sharded_cache(
        Path(args.out) / "cache.h5",
        IMAGE_FEATURES,
        windows,
        lambda batch: cond.image_tokens(batch[keys.IMAGES]),
        np.float16,
    )
    seconds = time.perf_counter() - t0
    rank = int(os.environ.get("RANK", "0"))
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    Path(args.out, f"rank{rank}.json").write_text(
        json.dumps({"build_s": seconds, "windows": len(windows), "peak_rss_mb": peak_mb})
    )


def arm(args, processes: int, threads: int) -> dict:
    out = Path(tempfile.mkdtemp(prefix=f"bench_cache_{processes}x{threads}_"))
    torchrun = Path(sys.executable).with_name("torchrun")
    cmd = [
        str(torchrun),
        "--standalone",
        "--nproc_per_node",
        str(processes),
        __file__,
        "--worker",
        "--out",
        str(out),
        "--data",
        args.data,
        "--tracks",
        args.tracks,
        "--tasks",
        *args.tasks,
    ]
    env = {**os.environ, "OMP_NUM_THREADS": str(threads)}
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode:
        raise SystemExit(f"{processes} process(es) failed:\n{proc.stderr[-3000:]}")
    ranks = [json.loads(Path(out, f"rank{r}.json").read_text()) for r in range(processes)]
    return {
        "processes": processes,
        "threads_per_process": threads,
        "launch_wall_s": round(wall, 2),
        "build_s": round(max(r["build_s"] for r in ranks), 2),
        "windows": ranks[0]["windows"],
        "peak_rss_mb_per_process": [round(r["peak_rss_mb"]) for r in ranks],
        "cache": str(out / "cache.h5"),
    }


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--worker", action="store_true")
    p.add_argument("--out")
    p.add_argument("--data", default=str(ROOT / "runs/main/data/metaworld"))
    p.add_argument("--tracks", default=str(ROOT / "runs/main/tracks/sim"))
    p.add_argument("--tasks", nargs="+", default=["door-open", "door-close", "hammer", "shelf-place"])
    args = p.parse_args()
    if args.worker:
        return worker(args)
    import h5py
    import numpy as np

    one = arm(args, 1, 1)
    two = arm(args, 2, 1)
    one_two_threads = arm(args, 1, 2)
    with h5py.File(one["cache"], "r") as a, h5py.File(two["cache"], "r") as b:
        identical = bool(np.array_equal(a["image_features"][:], b["image_features"][:]))
    print(
        json.dumps(
            {
                "what": "frozen ResNet-18 (224 px) image-token cache of the main job's windows, torchrun on CPU",
                "tasks": args.tasks,
                "arms": [one, two, one_two_threads],
                "speedup_2_processes_over_1": round(one["build_s"] / two["build_s"], 2),
                "speedup_2_processes_over_1_process_2_threads": round(one_two_threads["build_s"] / two["build_s"], 2),
                "caches_identical": identical,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
