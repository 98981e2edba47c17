"""The main job's cost: wall time and peak memory of every stage, as JSON.

Either runs the main job into a fresh folder (``--out_dir``, which must not exist, so nothing is
skipped) or reads the record of a finished run (``--from``): ``<out_dir>/main_job.json``, where the
main job writes each stage's wall time and the peak resident memory so far of its process and of
its largest finished worker.

    python benchmarks/bench_main_job.py --from runs/main
    OMP_NUM_THREADS=2 python benchmarks/bench_main_job.py --config configs/main.yaml --out_dir /tmp/main_bench
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path


def summarise(out_dir: Path) -> dict:
    record = json.loads((out_dir / "main_job.json").read_text())["stages"]
    stages = {}
    for name, rec in record.items():
        rss = rec.get("peak_rss_mb") or {}
        stages[name] = {
            "seconds": rec["seconds"],
            "skipped_last_run": rec.get("skipped", False),
            "peak_rss_mb": round(max(rss.get("self", 0), rss.get("children", 0))),
        }
    return {
        "out_dir": str(out_dir),
        "stages": stages,
        "stage_seconds_total": round(sum(s["seconds"] for s in stages.values()), 1),
        "peak_rss_mb": max((s["peak_rss_mb"] for s in stages.values()), default=None),
    }


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--from", dest="source", help="summarise the record of a finished main job")
    p.add_argument("--config", default="configs/main.yaml")
    p.add_argument("--out_dir", help="run the main job into this new folder")
    a = p.parse_args()
    if a.source:
        print(json.dumps(summarise(Path(a.source)), indent=2))
        return
    if not a.out_dir:
        p.error("give --from RUN or --out_dir NEW_FOLDER")
    out = Path(a.out_dir)
    if out.exists():
        p.error(f"{out} exists: the benchmark times a main job from scratch; name a new folder")
    cli = Path(sys.executable).with_name("amplify-wm")
    # The data and tracks paths follow out_dir, so nothing of another run is reused.
    cmd = [
        str(cli),
        "run",
        "--config",
        a.config,
        "--out_dir",
        str(out),
        "--data.out_dir",
        str(out / "data/metaworld"),
        "--tracks.data",
        str(out / "data/metaworld"),
        "--tracks.out_dir",
        str(out / "tracks"),
    ]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, env=os.environ.copy())
    result = summarise(out)
    result.update(
        {
            "wall_s": round(time.perf_counter() - t0, 1),
            "command": " ".join(cmd),
            "omp_num_threads": os.environ.get("OMP_NUM_THREADS"),
            "cpus": os.cpu_count(),
        }
    )
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
