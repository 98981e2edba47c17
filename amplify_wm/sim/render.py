"""Depth and body segmentation from ``mujoco.Renderer``: what the ``sim`` tracker needs from any
MuJoCo scene (Meta-World's ``MetaWorldEnv``, LIBERO's robosuite model in ``policy.libero_data``);
and renderers that share one render context per task in a process (``shared_context_renderer``).
A render context holds about 50 MB (Meta-World, 128 px, no shadow map; 110 MB with MuJoCo's 4096
px shadow map), an environment's model and data about 35 MB: a worker stepping 32 environments of
4 tasks peaks at 1.5 GB instead of 5.4 GB (``benchmarks/bench_eval_memory.py``, docs/RESULTS.md).

Images come out upright (row 0 at the top: ``mujoco.Renderer`` flips OpenGL's rows), so the pixel
grid is the camera's true view.
"""

from __future__ import annotations

import functools
import hashlib

import numpy as np

# What a model's render context (``mujoco.MjrContext``) is made from: the assets it uploads
# once. Everything else a frame shows (poses, colours, sizes, lights, cameras) reaches the
# renderer through the scene, which each ``SharedContextRenderer`` builds from its own model.
_CONTEXT_ASSETS = (
    "mesh_vert",
    "mesh_normal",
    "mesh_face",
    "mesh_texcoord",
    "mesh_facetexcoord",
    "tex_data",
    "tex_height",
    "tex_width",
    "tex_nchannel",
    "hfield_data",
    "hfield_nrow",
    "hfield_ncol",
    "mat_texid",
    "mat_texuniform",
    "mat_texrepeat",
    "skin_vert",
    "skin_face",
)
_CONTEXTS: dict[str, list] = {}  # fingerprint -> [the renderer owning the contexts, renderers using them]


def context_fingerprint(model, height: int, width: int) -> str:
    """Two models with the same fingerprint can share one render context: the same uploaded
    assets, framebuffer and quality settings, at the same image size."""
    digest = hashlib.blake2b(digest_size=16)
    for name in _CONTEXT_ASSETS:
        a = np.ascontiguousarray(getattr(model, name, np.zeros(0)))
        digest.update(f"{name}{a.shape}{a.dtype}".encode())
        digest.update(a.tobytes())
    q, g = model.vis.quality, model.vis.global_
    digest.update(repr((height, width, q.offsamples, q.shadowsize, g.offwidth, g.offheight)).encode())
    return digest.hexdigest()


def shared_context_renderer(model, height: int, width: int):
    """A ``mujoco.Renderer`` on ``model`` whose GL and render contexts are shared with every
    other one in this process made from a model with the same assets (``context_fingerprint``):
    the many environments of a batched rollout (``policy.rollouts``) then hold one context per
    task, not one each. Each renderer keeps its own scene, built from its own model and data, so its
    images are those of a renderer of its own (``tests/test_metaworld_env.py`` checks RGB, depth and
    segmentation pixel for pixel). A context is freed with the last renderer that uses it."""
    return _shared_renderer_class()(model, height, width)


@functools.cache
def _shared_renderer_class():
    import mujoco

    class SharedContextRenderer(mujoco.Renderer):
        """``mujoco.Renderer``'s own state, with the two contexts taken from the process's table
        (the first renderer of a fingerprint, made there, owns them)."""

        def __init__(self, model, height: int, width: int):
            key = context_fingerprint(model, height, width)
            if key not in _CONTEXTS:
                _CONTEXTS[key] = [mujoco.Renderer(model, height=height, width=width), 0]  # checks the framebuffer
            entry = _CONTEXTS[key]
            entry[1] += 1
            self._key = key
            self._width, self._height, self._model = width, height, model
            self._scene = mujoco.MjvScene(model=model, maxgeom=10000)
            self._scene_option = mujoco.MjvOption()
            self._rect = entry[0]._rect
            self._gl_context, self._mjr_context = entry[0]._gl_context, entry[0]._mjr_context
            self._depth_rendering = self._segmentation_rendering = False

        def close(self) -> None:
            if getattr(self, "_mjr_context", None) is None:  # closed, or __init__ did not finish
                return
            self._gl_context = self._mjr_context = None
            entry = _CONTEXTS[self._key]
            entry[1] -= 1
            if entry[1] == 0:
                del _CONTEXTS[self._key]
                entry[0].close()

    return SharedContextRenderer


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
