"""CoTracker (Karaev et al.), the tracker the paper used, from the user's local install.

Needs the ``cotracker`` package (not on PyPI: ``pip install git+https://github.com/facebookresearch/co-tracker``)
and a checkpoint file on disk (e.g. ``scaled_offline.pth``). Nothing is downloaded. The
checkpoint is read with ``torch.load(weights_only=True)``: no unpickling of arbitrary objects.

Shape legend: t - frames, h - horizon, n - points, b - windows in a batch.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from amplify_wm.data import keys
from amplify_wm.tracks.base import Tracker, TrackerUnavailable, pad_windows
from amplify_wm.tracks.grid import windows_with_padding


class CoTrackerTracker(Tracker):
    name = "cotracker"

    def __init__(self, checkpoint: str | None, device: str = "cpu", batch_windows: int = 8, window_len: int = 60):
        try:
            import torch
            from cotracker.predictor import CoTrackerPredictor
        except ImportError as err:
            raise TrackerUnavailable(
                "the `cotracker` tracker needs the cotracker package, which is not on PyPI: install it with "
                "`pip install git+https://github.com/facebookresearch/co-tracker` (or use --tracker opencv / sim)"
            ) from err
        if not checkpoint:
            raise TrackerUnavailable("the `cotracker` tracker needs a checkpoint: pass --cotracker.checkpoint PATH")
        path = Path(checkpoint)
        if not path.is_file():
            raise TrackerUnavailable(
                f"CoTracker checkpoint not found at {path}: download e.g. scaled_offline.pth from the CoTracker "
                "release page and pass its path with --cotracker.checkpoint (nothing is downloaded at run time)"
            )
        self.torch = torch
        self.device = torch.device(device)
        self.batch_windows = batch_windows
        predictor = CoTrackerPredictor(checkpoint=None, offline=True, window_len=window_len)
        state = torch.load(path, map_location="cpu", weights_only=True)
        if isinstance(state, dict) and "model" in state:
            state = state["model"]
        predictor.model.load_state_dict(state)
        self.model = predictor.to(self.device).eval()

    def track(self, episode, view, queries, horizon):
        torch = self.torch
        images = episode[keys.IMAGES][view]  # (t H W 3) uint8
        t_len, h_img, w_img = images.shape[:3]
        frames = windows_with_padding(t_len, horizon)  # (t h)
        xy = torch.from_numpy(queries[:, ::-1].copy()).float() - 0.5  # CoTracker: pixel centres at integers
        q = torch.cat([torch.zeros(len(queries), 1), xy], dim=1)  # (n 3): (frame, x, y)
        video = torch.from_numpy(images).permute(0, 3, 1, 2).float()  # (t 3 H W) in [0, 255]
        out_xy = np.zeros((t_len, horizon, len(queries), 2), np.float32)
        out_vis = np.zeros((t_len, horizon, len(queries)), bool)
        with torch.no_grad():
            for start in range(0, t_len, self.batch_windows):
                idx = frames[start : start + self.batch_windows]  # (b h)
                clip = video[torch.from_numpy(idx)].to(self.device)  # (b h 3 H W)
                queries_b = q[None].expand(len(idx), -1, -1).to(self.device)  # (b n 3)
                tracks, vis = self.model(clip, queries=queries_b)  # (b h n 2), (b h n)
                out_xy[start : start + len(idx)] = tracks.cpu().numpy()
                out_vis[start : start + len(idx)] = vis.cpu().numpy() > 0.5
        valid_len = np.minimum(horizon, t_len - np.arange(t_len))
        out_xy, out_vis = pad_windows(out_xy, valid_len), pad_windows(out_vis, valid_len)
        rc = out_xy[..., ::-1] + 0.5
        return np.ascontiguousarray(rc, dtype=np.float32), out_vis
