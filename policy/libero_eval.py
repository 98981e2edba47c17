"""LIBERO closed-loop evaluation behind the same rollout interface (``policy.rollouts``).

Shape legend: H W - image size, d - proprio dim (7 joints + 2 gripper, as ``amplify_wm.data.libero``).

Protocol (LIBERO's ``lifelong/evaluate.py``, the paper's): each task starts from its fixed init
states (LIBERO's ``<task>.pruned_init`` files, ``init_states/<problem folder>/``), the episode
runs at most ``max_env_steps`` = 600 control steps, success = the env's ``done`` (its task
predicate). LIBERO's own evaluation first holds a zero action for 5 steps so objects settle
(``settle_steps``). Frames come from the env upside down (``amplify_wm.data.libero``): they are
rotated upright here as in training, and proprio is joints + gripper qpos as in the demos.

Needs the ``libero`` package and its assets (``pip install libero`` with ``LIBERO_CONFIG_PATH``
set and LIBERO's ``assets`` / ``bddl_files`` / ``init_files`` folders); without them, a clear
``UserError`` names what is missing before any environment is made.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np

from amplify_wm.data.libero import ORIENTATIONS, upright
from amplify_wm.errors import InputNotFound, UserError
from policy.episodes import EpisodeSpec

LIBERO_SUITES = ("libero_spatial", "libero_object", "libero_goal", "libero_10", "libero_90")
LIBERO_CAMERAS = {"agentview": "agentview_image", "eye_in_hand": "robot0_eye_in_hand_image"}
INSTALL_HINT = ("LIBERO is not installed: `pip install libero` (the `libero` extra of amplify-wm, with "
                "robosuite 1.4 and mujoco 3.3.0), set LIBERO_CONFIG_PATH to a folder holding LIBERO's "
                "config.yaml, and download LIBERO's assets, bddl_files and init_files")  # fmt: skip


class LiberoUnavailable(UserError, ImportError):
    """LIBERO (the package or its asset files) is not installed here."""


@dataclasses.dataclass
class LiberoEvalConfig:
    """LIBERO rollouts: one suite's tasks from their fixed init states."""

    suite: str = "libero_10"
    tasks: list[int] | None = None  # task indices within the suite (default: all)
    episodes: int = 20  # init states per task (LIBERO ships 50)
    first_init: int = 0  # index of the first init state used
    cameras: list[str] = dataclasses.field(default_factory=lambda: ["agentview", "eye_in_hand"])
    image_size: tuple[int, int] = (128, 128)
    max_env_steps: int = 600  # the paper's LIBERO limit
    settle_steps: int = 5  # zero actions before the policy acts (LIBERO's evaluate.py)
    init_states_dir: str | None = None  # default: LIBERO's get_libero_path("init_states")

    def __post_init__(self):
        if self.suite not in LIBERO_SUITES:
            raise ValueError(f"suite must be one of {LIBERO_SUITES}, got {self.suite!r}")
        unknown = [c for c in self.cameras if c not in LIBERO_CAMERAS]
        if unknown or not self.cameras:
            raise ValueError(f"unknown LIBERO camera(s) {unknown}; available: {sorted(LIBERO_CAMERAS)}")
        if self.episodes < 1 or self.first_init < 0 or self.max_env_steps < 1 or self.settle_steps < 0:
            raise ValueError("episodes and max_env_steps must be >= 1, first_init and settle_steps >= 0")


def require_libero():
    """The ``libero.libero`` module, or a ``LiberoUnavailable`` naming what to install."""
    if not os.environ.get("LIBERO_CONFIG_PATH"):
        raise LiberoUnavailable(INSTALL_HINT + " (LIBERO_CONFIG_PATH is not set: LIBERO would stop and ask for "
                                "paths on import)")  # fmt: skip
    try:
        from libero import libero
    except ImportError as err:
        raise LiberoUnavailable(f"{INSTALL_HINT} ({err})") from err
    return libero


def load_init_states(path: str | os.PathLike) -> np.ndarray:
    """A LIBERO ``.pruned_init`` file -> (episodes, state) float64, read without unpickling code:
    ``torch.load(weights_only=True)`` with only numpy's array reconstruction allowed."""
    import torch

    path = Path(path)
    if not path.is_file():
        raise InputNotFound(f"LIBERO init-state file not found: {path}")
    core = getattr(np, "_core", None) or np.core  # numpy >= 2 renamed numpy.core (the same objects)
    allowed = [core.multiarray._reconstruct, np.ndarray, np.dtype, type(np.dtype(np.float64))]
    try:
        with torch.serialization.safe_globals(allowed):
            states = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:
        raise UserError(f"{path} is not a LIBERO init-state file (numpy array or tensor): {err}") from err
    states = states.numpy() if isinstance(states, torch.Tensor) else np.asarray(states)
    if states.ndim != 2 or not np.issubdtype(states.dtype, np.floating) or not np.isfinite(states).all():
        raise UserError(f"{path}: init states must be a finite (episodes, state) float array, got "
                        f"{states.dtype} {states.shape}")  # fmt: skip
    return states.astype(np.float64)


def pick_init_states(states: np.ndarray, cfg: LiberoEvalConfig, where: str) -> list[int]:
    """Indices of the init states this evaluation uses; refuses asking for more than the file has."""
    last = cfg.first_init + cfg.episodes
    if last > len(states):
        raise UserError(f"{where} holds {len(states)} init states; asked for {cfg.episodes} from index "
                        f"{cfg.first_init}")  # fmt: skip
    return list(range(cfg.first_init, last))


def libero_obs(raw: dict, cameras: list[str], proprio_dim: int = 9, orientation: str = "rotate180") -> dict:
    """One LIBERO observation -> ``{"images": {camera: (H W 3) upright}, "proprio": (d)}``: the
    renderer's upside-down frames turned as the policy's training frames were (the bundle's
    ``frame_orientation``: ``rotate180``, our default, or ``flip_vertical``, the authors' tracks;
    ``amplify_wm.data.libero``), proprio = 7 joint positions + 2 gripper qpos (the demos'
    ``joint_states`` + ``gripper_states``)."""
    images = {}
    for c in cameras:
        key = LIBERO_CAMERAS[c]
        if key not in raw:
            raise KeyError(f"the LIBERO observation has no {key!r} (camera {c}); it has {sorted(raw)}")
        images[c] = upright(np.asarray(raw[key]), orientation)
    proprio = np.concatenate([np.asarray(raw["robot0_joint_pos"]), np.asarray(raw["robot0_gripper_qpos"])])
    if proprio.shape != (proprio_dim,):
        raise ValueError(f"LIBERO proprio has {proprio.shape[0]} values, expected {proprio_dim}")
    return {"images": images, "proprio": proprio.astype(np.float32)}


def episode_specs(cfg: LiberoEvalConfig, task_index: int, init_indices: list[int], obs_names: list[str],
                  orientation: str = "rotate180") -> list[EpisodeSpec]:  # fmt: skip
    if orientation not in ORIENTATIONS:
        raise ValueError(f"orientation must be one of {ORIENTATIONS}, got {orientation!r}")
    extra = (("suite", cfg.suite), ("task_index", task_index), ("settle_steps", cfg.settle_steps),
             ("init_states_dir", cfg.init_states_dir or ""), ("orientation", orientation))  # fmt: skip
    return [EpisodeSpec("libero", f"{cfg.suite}/{task_index}", tuple(cfg.cameras), tuple(obs_names), i,
                        tuple(cfg.image_size), 1, cfg.max_env_steps, False, extra) for i in init_indices]  # fmt: skip


class LiberoEpisode:
    """A LIBERO episode for the rollout loop (created in the rollout workers)."""

    def __init__(self, spec: EpisodeSpec):
        libero = require_libero()
        from libero.libero import benchmark
        from libero.libero.envs import OffScreenRenderEnv

        opts = dict(spec.extra)
        suite = benchmark.get_benchmark_dict()[opts["suite"]]()
        task = suite.get_task(int(opts["task_index"]))
        init_dir = Path(opts["init_states_dir"] or libero.get_libero_path("init_states"))
        states = load_init_states(init_dir / task.problem_folder / task.init_states_file)
        if spec.seed >= len(states):
            raise UserError(f"{task.name}: init state {spec.seed} asked for, the file holds {len(states)}")
        self.init_state = states[spec.seed]
        self.spec, self.settle = spec, int(opts["settle_steps"])
        self.orientation = str(opts.get("orientation", "rotate180"))
        self.instruction = task.language
        bddl = Path(libero.get_libero_path("bddl_files")) / task.problem_folder / task.bddl_file
        h, w = spec.image_size
        self.env = OffScreenRenderEnv(bddl_file_name=str(bddl), camera_heights=h, camera_widths=w)
        self.env.seed(0)

    def _obs(self, raw) -> dict:
        obs = libero_obs(raw, list(self.spec.cameras), orientation=self.orientation)
        obs["images"] = {name: obs["images"][c] for c, name in zip(self.spec.cameras, self.spec.obs_names)}
        return obs

    def reset(self) -> dict:
        self.env.reset()
        raw = self.env.set_init_state(self.init_state)
        for _ in range(self.settle):
            raw, _, _, _ = self.env.step(np.zeros(7))
        return self._obs(raw)

    def step(self, action: np.ndarray) -> tuple[dict, bool, bool]:
        raw, _, done, _ = self.env.step(np.asarray(action, dtype=np.float64))
        return self._obs(raw), bool(done), bool(done)

    def close(self) -> None:
        self.env.close()
