"""Pieces the stage commands share: one training run, the device choice and the held-out tracks GIF.

Shape legend: t - frames (one window per frame), v - views, h - track horizon, n - points.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from amplify_wm.data import keys
from amplify_wm.data.dataset import WindowDataset


def train_stage(model, train_set, val_set, cfg, model_extra: dict) -> dict:
    """Train ``model`` with the one trainer into ``cfg.out_dir`` (its config saved beside the run);
    ``model_extra`` is recorded in the saved model (its data / text configs). Returns the summary."""
    from amplify_wm.config import save_config, to_dict
    from amplify_wm.training.trainer import Trainer

    out = Path(cfg.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    save_config(cfg, out / "config.yaml")
    trainer = Trainer(model, train_set, val_set, cfg.train, out, run_config=to_dict(cfg), model_extra=model_extra)
    result = trainer.fit()
    n_params = sum(p.numel() for p in model.parameters())
    return {"out_dir": str(out), "model": str(out / "model"), "parameters": n_params, **result}


def resolve_device(choice: str) -> torch.device:
    """``auto`` = the GPU when there is one; else the device named."""
    if choice == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(choice)


def episodes_per_task(windows: WindowDataset, max_tasks: int) -> list[int]:
    """The first episode of each of the first ``max_tasks`` tasks of the split (dataset episode indices)."""
    seen, out = set(), []
    for e, ref in enumerate(windows.refs):
        if ref.task not in seen and len(out) < max_tasks:
            seen.add(ref.task)
            out.append(e)
    return out


def tracks_gif(windows: WindowDataset, predict: Callable[[list[int]], dict[str, np.ndarray]], path: str | Path,
               max_tasks: int = 4) -> Path:  # fmt: skip
    """True tracks next to each prediction, over every frame of one held-out episode per task.

    ``predict(sample_indices)`` returns ``{label: (t h n 2)}`` predicted tracks of the first view
    of those samples (one per frame); the episodes of up to ``max_tasks`` tasks play one after another.
    """
    from amplify_wm.tracks.viz import render_track_video

    frames, true, panels = [], [], {}
    for episode in episodes_per_task(windows, max_tasks):
        idx = windows.episode_windows(episode).tolist()
        view = windows.sample_views(idx[0])[0]
        frames.append(windows.frames(episode, view, np.arange(len(idx))))  # (t H W 3)
        true.append(np.stack([windows[i][keys.TRACKS][0].numpy() for i in idx]))  # (t h n 2)
        for label, tracks in predict(idx).items():
            panels.setdefault(label, []).append(tracks)
    return render_track_video(np.concatenate(frames), np.concatenate(true), path, label="true",
                              side_by_side={k: np.concatenate(v) for k, v in panels.items()},
                              image_size=tuple(windows.cfg.image_size))  # fmt: skip
