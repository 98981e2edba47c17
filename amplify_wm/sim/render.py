"""Depth and body segmentation from ``mujoco.Renderer``: what the ``sim`` tracker needs from any
MuJoCo scene (Meta-World's ``MetaWorldEnv``, LIBERO's robosuite model in ``policy.libero_data``).

Images come out upright (row 0 at the top: ``mujoco.Renderer`` flips OpenGL's rows), so the pixel
grid is the camera's true view.
"""

from __future__ import annotations

import numpy as np


def geometry_renderer(model, height: int, width: int):
    """A ``mujoco.Renderer`` for depth and segmentation only, with the fast settings (no
    multisampling, shadows, reflections or skybox: none changes depth or segmentation, measured
    identical on LIBERO, 1.5x faster) set on the renderer alone, so a model whose RGB frames another
    renderer draws (robosuite's) keeps its look."""
    import mujoco

    saved = model.vis.quality.offsamples
    model.vis.quality.offsamples = 0  # read once, when the renderer's buffers are made
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    finally:
        model.vis.quality.offsamples = saved
    for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION, mujoco.mjtRndFlag.mjRND_SKYBOX):
        renderer.scene.flags[flag] = 0
    return renderer


def depth_and_bodies(renderer, model, data, camera: str, scene_option) -> tuple[np.ndarray, np.ndarray]:
    """Depth along the view axis in metres (H W) float32 and the body seen at each pixel (H W)
    int16 (-1 where no geom is hit), both in the true view."""
    import mujoco

    renderer.enable_depth_rendering()
    renderer.update_scene(data, camera=camera, scene_option=scene_option)
    depth = renderer.render().astype(np.float32)
    renderer.disable_depth_rendering()
    renderer.enable_segmentation_rendering()
    renderer.update_scene(data, camera=camera, scene_option=scene_option)
    seg = renderer.render()
    renderer.disable_segmentation_rendering()
    geom_ids, obj_types = seg[..., 0], seg[..., 1]
    is_geom = (obj_types == int(mujoco.mjtObj.mjOBJ_GEOM)) & (geom_ids >= 0)
    body = np.full(geom_ids.shape, -1, dtype=np.int16)
    body[is_geom] = model.geom_bodyid[geom_ids[is_geom]]
    return depth, body
