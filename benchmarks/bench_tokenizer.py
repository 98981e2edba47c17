"""Motion-tokenizer speed on this machine, printed as JSON.

    .venv/bin/python benchmarks/bench_tokenizer.py [--data runs/main/data/metaworld --tracks runs/main/tracks/sim]

1. Training samples/s (forward + backward + AdamW step) and encode latency per batch, for the
   `tiny` and `paper` model presets, on tracks of each preset's shape.
2. Data loader samples/s (WindowDataset over the main job's track files, 0 and 2 workers) next to
   the `tiny` trainer's consumption: the loader must outpace the trainer. HDF5 opens are counted
   to show files stay open (one open per file and worker, not per item).
3. Peak resident memory.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from _common import train_step_seconds  # noqa: E402

from amplify_wm.commands.tokenizer import TrainTokenizerConfig  # noqa: E402
from amplify_wm.config import load_config  # noqa: E402
from amplify_wm.data import dataset as dataset_module  # noqa: E402
from amplify_wm.data.dataset import DataConfig, WindowDataset  # noqa: E402
from amplify_wm.models.tokenizer import MotionTokenizer  # noqa: E402
from amplify_wm.training.trainer import default_collate  # noqa: E402


def random_walk_tracks(b: int, cfg) -> torch.Tensor:
    """(b v t n 2) tracks of the preset's shape: a grid with small random steps (speed does not depend on values)."""
    g = torch.Generator().manual_seed(0)
    start = torch.rand(b, cfg.num_views, 1, cfg.num_points, 2, generator=g) * 1.8 - 0.9
    steps = torch.randn(b, cfg.num_views, cfg.horizon - 1, cfg.num_points, 2, generator=g) * 0.01
    return torch.cat([start, start + steps.cumsum(2)], dim=2).clamp(-1, 1)


def bench_model(preset: str, batch: int, steps: int) -> dict:
    cfg = load_config(TrainTokenizerConfig, ROOT / f"configs/tokenizer/{preset}.yaml").model
    torch.manual_seed(0)
    model = MotionTokenizer(cfg)
    opt = torch.optim.AdamW(model.parameters(), lr=1e-4)
    data = {"tracks": random_walk_tracks(batch, cfg)}
    model.train()
    times = train_step_seconds(model, opt, data, steps)  # after one untimed warm-up step
    model.eval()
    enc = []
    with torch.no_grad():
        for i in range(6):
            t0 = time.perf_counter()
            model.encode(data["tracks"])
            if i:
                enc.append(time.perf_counter() - t0)
    step_s = sorted(times)[len(times) // 2]
    return {
        "preset": preset,
        "parameters": sum(p.numel() for p in model.parameters()),
        "paper_parameters": 31_000_000 if preset == "paper" else None,
        "views": cfg.num_views,
        "batch": batch,
        "train_step_s_median": step_s,
        "train_samples_per_s": batch / step_s,
        "encode_ms_per_batch_median": 1000 * sorted(enc)[len(enc) // 2],
    }


def bench_loader(data: str, tracks: str, workers: int, batches: int, batch: int) -> dict:
    opens = {"n": 0}
    real_open = dataset_module.open_h5

    def counting_open(path, *a, **kw):
        opens["n"] += 1
        return real_open(path, *a, **kw)

    dataset_module.open_h5 = counting_open  # counts opens in this process (workers: see below)
    ds = WindowDataset(DataConfig(data=data, tracks=tracks), "train")
    index_opens = opens["n"]  # one metadata open per file while indexing
    loader = torch.utils.data.DataLoader(
        ds,
        batch_size=batch,
        shuffle=True,
        num_workers=workers,
        collate_fn=default_collate,
        drop_last=True,
        persistent_workers=workers > 0,
    )
    n = 0
    it = iter(loader)
    next(it)  # start-up (worker spawn) is not counted
    t0 = time.perf_counter()
    for _ in range(batches):
        try:
            b = next(it)
        except StopIteration:
            it = iter(loader)
            b = next(it)
        n += b["tracks"].shape[0]
    dt = time.perf_counter() - t0
    item_opens = opens["n"] - index_opens
    dataset_module.open_h5 = real_open
    out = {
        "workers": workers,
        "batch": batch,
        "samples_per_s": n / dt,
        "windows": len(ds),
        "files": len(ds.track_files),
    }
    if workers == 0:  # in-process: every open is visible
        out["hdf5_opens_while_loading"] = item_opens
        out["items_loaded"] = n + batch
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default="runs/main/data/metaworld")
    ap.add_argument("--tracks", default="runs/main/tracks/sim")
    ap.add_argument("--steps", type=int, default=5)
    args = ap.parse_args()
    torch.set_num_threads(torch.get_num_threads())
    tiny = bench_model("tiny", batch=32, steps=args.steps)
    paper = bench_model("paper", batch=8, steps=max(2, args.steps // 2))
    loaders = [bench_loader(args.data, args.tracks, w, batches=40, batch=32) for w in (0, 2)]
    best = max(x["samples_per_s"] for x in loaders)
    result = {
        "machine": {"threads": torch.get_num_threads(), "cuda": torch.cuda.is_available()},
        "tokenizer": [tiny, paper],
        "loader": loaders,
        "loader_over_tiny_trainer": best / tiny["train_samples_per_s"],
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "peak_rss_children_mb": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024,
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
