"""Exact ground-truth tracks from the simulator (the reference every other tracker is scored
against).

Each grid pixel of frame t is unprojected with the rendered depth, attached to the body the
segmentation shows there, moved rigidly with that body's recorded pose through t..t+h-1 and
projected back with the camera of each frame. Visible = inside the image, in front of the camera
and not behind the rendered depth at its new pixel. Positions off the image are held at its border
(where the loader clamps them), and a point behind the camera keeps its last position in front.

Shape legend: t - frames, h - horizon, n - points, b - bodies.
Camera frame (MuJoCo): x right, y up, looking along -z; ``cam_mat`` columns are those axes in
the world. Pixel coordinates are continuous (the image spans [0, W] x [0, H]). The stored frames
may be the true view turned: ``flip = (rows, cols)`` says which axes of the true view's pixel grid
are reversed in them (Meta-World's upside-down corner cameras: both; LIBERO read ``rotate180``:
the columns; ``flip_vertical``, the true view: neither), and the episode's ``sim`` cameras say it
(``flip_rows``, ``flip_cols``) for the orientation its frames were read in.
"""

from __future__ import annotations

import numpy as np

from amplify_wm.data.keys import SIM
from amplify_wm.data.reader import DataError
from amplify_wm.tracks.base import Tracker
from amplify_wm.tracks.grid import windows_with_padding


def _focal(fovy_deg: float, height: int) -> float:
    return 0.5 * height / np.tan(np.deg2rad(fovy_deg) / 2)


def _flips(flip: bool | tuple[bool, bool]) -> tuple[bool, bool]:
    """``True`` (rotated 180°) -> both axes; else (rows, cols)."""
    return (flip, flip) if isinstance(flip, bool | np.bool_) else (bool(flip[0]), bool(flip[1]))


def project(
    points: np.ndarray,  # (… 3) world
    cam_pos: np.ndarray,  # (… 3)
    cam_mat: np.ndarray,  # (… 3 3)
    fovy: float,
    image_size: tuple[int, int],
    flip: bool | tuple[bool, bool],
) -> tuple[np.ndarray, np.ndarray]:
    """World points -> (row, col) pixels (… 2) of the stored frames and depth along the view axis (…)."""
    h, w = image_size
    f = _focal(fovy, h)
    p_cam = np.einsum("...ji,...j->...i", cam_mat, points - cam_pos)  # R^T (p - c)
    depth = -p_cam[..., 2]
    safe = np.where(np.abs(depth) < 1e-9, 1e-9, depth)
    col = w / 2 + f * p_cam[..., 0] / safe
    row = h / 2 - f * p_cam[..., 1] / safe
    flip_rows, flip_cols = _flips(flip)
    row = h - row if flip_rows else row
    col = w - col if flip_cols else col
    return np.stack([row, col], axis=-1), depth


def unproject(
    rc: np.ndarray,  # (… 2) (row, col) pixels
    depth: np.ndarray,  # (…) along the view axis
    cam_pos: np.ndarray,  # (… 3)
    cam_mat: np.ndarray,  # (… 3 3)
    fovy: float,
    image_size: tuple[int, int],
    flip: bool | tuple[bool, bool],
) -> np.ndarray:
    """(row, col) pixels of the stored frames with depth -> world points (… 3)."""
    h, w = image_size
    f = _focal(fovy, h)
    row, col = rc[..., 0], rc[..., 1]
    flip_rows, flip_cols = _flips(flip)
    row = h - row if flip_rows else row
    col = w - col if flip_cols else col
    p_cam = np.stack([(col - w / 2) / f * depth, -(row - h / 2) / f * depth, -depth], axis=-1)
    return np.einsum("...ij,...j->...i", cam_mat, p_cam) + cam_pos


class SimTracker(Tracker):
    """Ground truth from recorded depth, segmentation and body poses."""

    name = "sim"
    needs_sim = True

    def __init__(self, depth_tolerance: float = 0.01):
        self.depth_tolerance = depth_tolerance  # metres, plus 1% of the depth, for visibility

    def track(self, episode, view, queries, horizon):
        if SIM not in episode:
            raise DataError("the `sim` tracker needs episodes recorded with simulator state (record_sim=true)")
        sim = episode[SIM]
        cam = sim["cameras"][view]
        depth, body_id = cam["depth"], cam["body_id"].astype(np.int64)  # (t H W)
        t_len, h_img, w_img = depth.shape
        size = (h_img, w_img)
        fovy, flip = cam["fovy"], (cam["flip_rows"], cam["flip_cols"])
        cam_pos, cam_mat = cam["cam_pos"], cam["cam_mat"]  # (t 3), (t 3 3)
        xpos, xmat = sim["body_xpos"], sim["body_xmat"]  # (t b 3), (t b 3 3)

        # 1. Seed: unproject every grid point of every frame, attach it to the body it lies on.
        pix = np.clip(np.floor(queries).astype(np.int64), 0, [h_img - 1, w_img - 1])  # (n 2)
        d0 = depth[:, pix[:, 0], pix[:, 1]]  # (t n)
        body = body_id[:, pix[:, 0], pix[:, 1]]  # (t n)
        body = np.where(body < 0, 0, body)  # background: far away and static (the world body)
        rc0 = np.broadcast_to(queries, (t_len, *queries.shape))
        world0 = unproject(rc0, d0, cam_pos[:, None], cam_mat[:, None], fovy, size, flip)  # (t n 3)
        t_idx = np.arange(t_len)[:, None]
        r0, x0 = xmat[t_idx, body], xpos[t_idx, body]  # (t n 3 3), (t n 3)
        local = np.einsum("tnji,tnj->tni", r0, world0 - x0)  # body frame

        # 2. Move with the body through each window and project with that frame's camera.
        frames = windows_with_padding(t_len, horizon)  # (t h)
        bodies = np.broadcast_to(body[:, None, :], (t_len, horizon, body.shape[1]))  # (t h n)
        s = np.broadcast_to(frames[:, :, None], bodies.shape)
        world = np.einsum("thnij,tnj->thni", xmat[s, bodies], local) + xpos[s, bodies]  # (t h n 3)
        rc, z = project(world, cam_pos[frames][:, :, None], cam_mat[frames][:, :, None], fovy, size, flip)

        # 3. Visible when in the image and not behind what was rendered there.
        inside = (rc[..., 0] >= 0) & (rc[..., 0] < h_img) & (rc[..., 1] >= 0) & (rc[..., 1] < w_img) & (z > 0)
        # Compare with the farthest of the 2x2 pixels around the point, so points on a pixel
        # border or a silhouette edge are not lost to rounding.
        r0 = np.floor(rc[..., 0] - 0.5).astype(np.int64)
        c0 = np.floor(rc[..., 1] - 0.5).astype(np.int64)
        rendered = np.zeros(z.shape, np.float32)
        for dr in (0, 1):
            for dc in (0, 1):
                pr = np.clip(r0 + dr, 0, h_img - 1)
                pc = np.clip(c0 + dc, 0, w_img - 1)
                rendered = np.maximum(rendered, depth[s, pr, pc])
        vis = inside & (z <= rendered * 1.01 + self.depth_tolerance)
        # 4. Off-image points are held at the image's border, where the loader clamps them anyway
        #    (and a 2-D tracker reports them). A point behind the camera (a moving one: eye-in-hand)
        #    has no projection at all, only a mirrored one: it keeps its last position in front.
        for k in range(1, horizon):
            behind = z[:, k] <= 0
            rc[:, k][behind] = rc[:, k - 1][behind]
        rc = np.clip(rc, 0.0, [h_img, w_img])
        return rc.astype(np.float32), vis
