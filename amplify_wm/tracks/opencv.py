"""Offline tracker for any video: pyramidal Lucas–Kanade or DIS optical flow (OpenCV).

Batched over windows: at each frame pair (s, s+1) the points of every window alive there (up
to h-1 windows x n points) are advanced in one call, so a video costs t-1 flow steps, not t*h.

Shape legend: t - frames, h - horizon, n - points, m - windows alive at a frame pair.
"""

from __future__ import annotations

import cv2
import numpy as np

from amplify_wm.data import keys
from amplify_wm.tracks.base import Tracker, pad_windows


class OpenCVTracker(Tracker):
    """``method="lk"``: pyramidal Lucas–Kanade on the points; ``method="dis"``: dense DIS flow per
    frame pair, sampled bilinearly at the points. Visibility: in the image and forward–backward
    consistent within ``fb_threshold`` pixels (a failed LK status also counts as lost)."""

    name = "opencv"

    def __init__(self, method: str = "lk", win_size: int = 15, levels: int = 3, fb_threshold: float = 1.0):
        if method not in ("lk", "dis"):
            raise ValueError(f"opencv tracker method must be 'lk' or 'dis', got {method!r}")
        self.method = method
        self.win_size = win_size
        self.levels = levels
        self.fb_threshold = fb_threshold
        self._criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01)
        self._dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM) if method == "dis" else None

    # ---------------------------------------------------------------- one frame pair
    def _lk(self, a: np.ndarray, b: np.ndarray, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Advance (m 2) xy points from gray image a to b; returns new xy and a per-point ok flag."""
        p0 = xy.reshape(-1, 1, 2).astype(np.float32)
        kw = dict(winSize=(self.win_size, self.win_size), maxLevel=self.levels, criteria=self._criteria)
        p1, st1, _ = cv2.calcOpticalFlowPyrLK(a, b, p0, None, **kw)
        p0r, st2, _ = cv2.calcOpticalFlowPyrLK(b, a, p1, None, **kw)
        fb = np.linalg.norm((p0r - p0).reshape(-1, 2), axis=-1)
        ok = (st1.ravel() == 1) & (st2.ravel() == 1) & (fb < self.fb_threshold)
        return p1.reshape(-1, 2), ok

    def _dis_step(self, a: np.ndarray, b: np.ndarray, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        fwd = self._dis.calc(a, b, None)
        bwd = self._dis.calc(b, a, None)
        p1 = xy + _sample(fwd, xy)
        back = p1 + _sample(bwd, p1)
        ok = np.linalg.norm(back - xy, axis=-1) < self.fb_threshold
        return p1, ok

    # ---------------------------------------------------------------- whole video
    def track(self, episode, view, queries, horizon):
        images = episode[keys.IMAGES][view]  # (t H W 3) uint8
        t_len, h_img, w_img = images.shape[:3]
        gray = [cv2.cvtColor(img, cv2.COLOR_RGB2GRAY) for img in images]
        n = len(queries)
        xy0 = queries[:, ::-1].astype(np.float32) - 0.5  # OpenCV: pixel centres at integers
        pos = np.zeros((t_len, horizon, n, 2), np.float32)
        ok = np.ones((t_len, horizon, n), bool)
        pos[:, 0] = xy0
        step = self._lk if self.method == "lk" else self._dis_step
        for s in range(t_len - 1):
            # Windows t alive at pair (s, s+1) are at step k = s - t, with 0 <= k <= h-2.
            ts = np.arange(max(0, s - horizon + 2), s + 1)
            ks = s - ts
            new, good = step(gray[s], gray[s + 1], pos[ts, ks].reshape(-1, 2))
            pos[ts, ks + 1] = new.reshape(len(ts), n, 2)
            ok[ts, ks + 1] = ok[ts, ks] & good.reshape(len(ts), n)
        valid_len = np.minimum(horizon, t_len - np.arange(t_len))
        pos = pad_windows(pos, valid_len)
        ok = pad_windows(ok, valid_len)
        rc = pos[..., ::-1] + 0.5
        inside = (rc[..., 0] >= 0) & (rc[..., 0] < h_img) & (rc[..., 1] >= 0) & (rc[..., 1] < w_img)
        return np.ascontiguousarray(rc, dtype=np.float32), ok & inside


def _sample(flow: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Bilinear sample of a (H W 2) flow field at (m 2) xy points."""
    mx = xy[:, 0].astype(np.float32).reshape(1, -1)
    my = xy[:, 1].astype(np.float32).reshape(1, -1)
    out = cv2.remap(flow, mx, my, interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out.reshape(-1, 2)
