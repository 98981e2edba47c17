"""Zero motion on the windows the trainer validates on: the first ``--windows`` held-out windows.

    .venv/bin/python scripts/experiments/zero_motion_val.py --config configs/tokenizer/experiments.yaml --windows 1280

The trainer's curve points (``train.eval_batches`` x ``train.batch_size`` windows, in order, one
process) score a prefix of the held-out split; this prints zero motion's metrics on that prefix,
all points and moving points (weighted by point-steps, as the trainer weights the model's).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from amplify_wm.commands.tokenizer import TrainTokenizerConfig  # noqa: E402
from amplify_wm.config import load_config  # noqa: E402
from amplify_wm.data import keys  # noqa: E402
from amplify_wm.data.dataset import WindowDataset  # noqa: E402
from amplify_wm.metrics import moving_points, track_metrics  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--config", required=True)
    ap.add_argument("--windows", type=int, default=1280)
    args = ap.parse_args()
    cfg = load_config(TrainTokenizerConfig, args.config, [])
    ds = WindowDataset(cfg.data, "val", fields=(keys.TRACKS,))
    n = min(args.windows, len(ds))
    true = torch.stack([ds[i][keys.TRACKS] for i in range(n)])  # (n v t p 2)
    ds.close()
    zero = true[:, :, :1].expand_as(true)
    moving = moving_points(true, cfg.data.image_size)
    print(
        json.dumps(
            {
                "windows": n,
                "of": len(ds),
                "moving_share": float(moving.float().mean()),
                "all": track_metrics(zero, true, cfg.data.image_size),
                "moving": track_metrics(zero, true, cfg.data.image_size, valid=moving),
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
