"""Meta-World (`-v3`, Farama ``metaworld`` 3.x) with fast offscreen rendering and the camera
geometry the ``sim`` tracker needs.

Shape legend: H, W - image size; b - bodies.

- Control runs at ``80 Hz / frame_stride``: each ``step`` repeats one action ``frame_stride``
  times (Meta-World steps at 80 Hz: timestep 2.5 ms x frame_skip 5), so observations, proprio
  and actions stay aligned frame by frame, in recording and in closed-loop rollouts alike.
- Images are rendered with ``mujoco.Renderer`` at H x W with shadows, reflections and
  multisampling off (~7x faster to render) and sites hidden; the environments of one task in
  a process share its render context (``amplify_wm.sim.render.shared_context_renderer``). Cameras
  whose up axis points down in the world (``corner``, ``corner2``, ...) are rotated by 180° so
  images are upright; the projection maths below applies the same rotation.
"""

from __future__ import annotations

import logging
import warnings

import numpy as np

import amplify_wm.sim  # noqa: F401  (sets MUJOCO_GL before mujoco loads)
from amplify_wm.data.reader import DataError
from amplify_wm.sim.render import depth_and_bodies, shared_context_renderer

log = logging.getLogger(__name__)

#: AVDC's eleven Meta-World tasks (Ko et al. 2023), the default task list.
AVDC_TASKS = (
    "door-open",
    "door-close",
    "basketball",
    "shelf-place",
    "button-press",
    "button-press-topdown",
    "faucet-close",
    "faucet-open",
    "handle-press",
    "hammer",
    "assembly",
)

#: Language instructions, one per v3 task; a name not listed falls back to itself with dashes as spaces.
INSTRUCTIONS = {
    "door-open": "open the door",
    "door-close": "close the door",
    "basketball": "put the ball into the basket",
    "shelf-place": "place the puck on the shelf",
    "button-press": "press the button",
    "button-press-topdown": "press the button from the top",
    "faucet-close": "turn the faucet handle to close it",
    "faucet-open": "turn the faucet handle to open it",
    "handle-press": "press the handle down",
    "hammer": "hammer the nail into the wall",
    "assembly": "put the ring onto the peg",
    "drawer-open": "open the drawer",
    "drawer-close": "close the drawer",
    "window-open": "slide the window open",
    "window-close": "slide the window closed",
    "pick-place": "pick up the puck and place it at the goal",
    "push": "push the puck to the goal",
    "reach": "reach the goal",
    # The other v3 tasks, after Meta-World's own task descriptions (Yu et al. 2019, appendix).
    "bin-picking": "move the puck from one bin into the other",
    "box-close": "put the lid on the box",
    "button-press-topdown-wall": "press the button from the top behind the wall",
    "button-press-wall": "press the button behind the wall",
    "coffee-button": "press the button on the coffee machine",
    "coffee-pull": "pull the mug out of the coffee machine",
    "coffee-push": "push the mug under the coffee machine",
    "dial-turn": "turn the dial",
    "disassemble": "take the ring off the peg",
    "door-lock": "lock the door",
    "door-unlock": "unlock the door",
    "hand-insert": "put the gripper into the hole",
    "handle-press-side": "press the handle down from the side",
    "handle-pull": "pull the handle up",
    "handle-pull-side": "pull the handle up from the side",
    "lever-pull": "pull the lever up",
    "peg-insert-side": "insert the peg into the hole from the side",
    "peg-unplug-side": "unplug the peg from the side",
    "pick-out-of-hole": "pick the puck out of the hole",
    "pick-place-wall": "pick up the puck and place it at the goal behind the wall",
    "plate-slide": "slide the plate into the cabinet",
    "plate-slide-back": "slide the plate out of the cabinet",
    "plate-slide-back-side": "slide the plate out of the cabinet from the side",
    "plate-slide-side": "slide the plate into the cabinet from the side",
    "push-back": "pull the puck back to the goal",
    "push-wall": "push the puck to the goal behind the wall",
    "reach-wall": "reach the goal behind the wall",
    "soccer": "kick the ball into the goal",
    "stick-pull": "pull the box with the stick",
    "stick-push": "push the box with the stick",
    "sweep": "sweep the puck off the table",
    "sweep-into": "sweep the puck into the hole",
}

CONTROL_HZ_SIM = 80.0  # Meta-World: 1 / (0.0025 s * frame_skip 5)


def instruction_for(task: str) -> str:
    return INSTRUCTIONS.get(task, task.replace("-", " "))


def available_tasks() -> list[str]:
    import metaworld

    return sorted(name.removesuffix("-v3") for name in metaworld.ALL_V3_ENVIRONMENTS)


def check_tasks(tasks) -> None:
    known = set(available_tasks())
    unknown = [t for t in tasks if t not in known]
    if unknown:
        raise DataError(f"unknown Meta-World task(s) {unknown}; available -v3 tasks: {sorted(known)}")


def camera_names(task: str) -> list[str]:
    """The cameras of ``task``'s scene, read from its MuJoCo model (no renderer is made)."""
    import mujoco

    check_tasks([task])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = make_task_env(f"{task}-v3")
    try:
        model = env.unwrapped.model
        return [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
    finally:
        env.close()


def check_cameras(tasks, cameras) -> None:
    """Every camera exists in every task's scene; checked before any worker starts."""
    check_tasks(tasks)
    for task in tasks:
        names = camera_names(task)
        unknown = [c for c in cameras if c not in names]
        if unknown:
            raise DataError(f"unknown camera(s) {unknown} for {task}; available: {names}")


def make_task_env(env_name: str):
    """The task's environment as ``gym.make("Meta-World/MT1", env_name=...)`` sets it up (goal
    observable, v2 reward), without building the MT1 benchmark: that resets a fresh environment 52
    times to draw 50 goals we never use (episodes draw theirs from the seed, ``MetaWorldEnv.reset``),
    4 of the 6 s an environment took to make. The same episodes, step for step
    (``tests/test_sim_env.py``)."""
    from metaworld.env_dict import ALL_V3_ENVIRONMENTS

    env = ALL_V3_ENVIRONMENTS[env_name](reward_function_version="v2")
    env._set_task_called = True  # what set_task(one of MT1's tasks) leaves, less the goal it freezes
    env._freeze_rand_vec = False
    if env._partially_observable:  # MT1 (_MT_OVERRIDE): the goal is observable
        env._partially_observable = False
        env.__dict__.pop("sawyer_observation_space", None)  # a cached property of the observability
    return env


class MetaWorldEnv:
    """One Meta-World task with a scripted expert and offscreen cameras."""

    def __init__(
        self,
        task: str,
        cameras: tuple[str, ...] | list[str] = ("corner",),
        image_size: tuple[int, int] = (128, 128),
        frame_stride: int = 4,
        seed: int = 0,
    ):
        import mujoco
        from metaworld.policies import ENV_POLICY_MAP

        # The scripted experts warn on every call that their gains saturate; the env clips anyway.
        warnings.filterwarnings("ignore", message=r"Constant\(s\) may be too high")
        check_tasks([task])
        self.task = task
        self.image_size = tuple(image_size)
        self.frame_stride = int(frame_stride)
        env_name = f"{task}-v3"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.env = make_task_env(env_name)
        self.model = self.env.unwrapped.model
        self.data = self.env.unwrapped.data
        self.expert = ENV_POLICY_MAP[env_name]()
        self.max_env_steps = int(self.env.unwrapped.max_path_length)

        cam_names = [mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(self.model.ncam)]
        unknown = [c for c in cameras if c not in cam_names]
        if unknown:
            self.env.close()
            raise DataError(f"unknown camera(s) {unknown} for {task}; available: {cam_names}")
        self.cameras = tuple(cameras)
        self.cam_ids = {c: cam_names.index(c) for c in cameras}

        # Fast rendering settings: multisampling off. No light casts a shadow, so the 4096 px shadow
        # map (65 MB per render context) is never drawn: shadowsize 0 leaves every pixel as it was.
        self.model.vis.quality.offsamples = 0
        self.model.vis.quality.shadowsize = 0
        self.model.light_castshadow[:] = 0
        self.model.mat_reflectance[:] = 0
        h, w = self.image_size
        # One render context per task in this process, however many episodes of it are stepped.
        self.renderer = shared_context_renderer(self.model, h, w)
        self.scene_option = mujoco.MjvOption()
        self.scene_option.sitegroup[:] = 0  # sites are markers, not objects: keep them out of images
        self._mujoco = mujoco
        self._obs = None

    # ---------------------------------------------------------------- episode control
    def reset(self, seed: int) -> np.ndarray:
        # The MT1 wrapper draws one of 50 fixed tasks from an RNG that ``reset(seed=...)`` does
        # not seed, so episodes would not be reproducible from their seed. Instead seed the
        # environment itself and draw object/goal positions from its seeded RNG
        # (Meta-World's ``seeded_rand_vec``): the episode is a function of ``seed`` alone.
        env = self.env.unwrapped
        env._freeze_rand_vec = False
        env.seeded_rand_vec = True
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            env.seed(int(seed))
            env.reset()
            # The observation returned by reset can hold site positions from before the reset
            # (door-open's handle, measured): recompute it from the reset state.
            self._mujoco.mj_forward(self.model, self.data)
            obs = env._get_obs()
            env._prev_obs = obs[:18].copy()
            obs = np.array(env._get_obs(), dtype=np.float64)  # a copy: Meta-World reuses buffers
        self._obs = obs
        return obs

    def expert_action(self) -> np.ndarray:
        # A copy: some scripted experts modify the observation in place. Clipped to the action
        # space as `step` does, so the recorded action is the one executed (experts exceed +-1).
        action = np.asarray(self.expert.get_action(self._obs.copy()), dtype=np.float32)
        return np.clip(action, -1.0, 1.0)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, bool, bool]:
        """Apply ``action`` for ``frame_stride`` simulator steps.  Returns (obs, success, done)."""
        success = done = False
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for _ in range(self.frame_stride):
                obs, _, terminated, truncated, info = self.env.unwrapped.step(np.clip(action, -1.0, 1.0))
                success |= bool(info.get("success", 0.0))
                if terminated or truncated:
                    done = True
                    break
        self._obs = np.array(obs, dtype=np.float64)  # a copy: Meta-World reuses buffers
        return self._obs, success, done

    @staticmethod
    def proprio(obs: np.ndarray) -> np.ndarray:
        """End-effector position (3) + gripper opening (1); no privileged object state."""
        return np.asarray(obs[:4], dtype=np.float32)

    @property
    def instruction(self) -> str:
        return instruction_for(self.task)

    # ---------------------------------------------------------------- rendering
    def camera_pose(self, camera: str) -> tuple[np.ndarray, np.ndarray]:
        """World position (3) and rotation (3 3) whose columns are the camera's x, y, z axes."""
        i = self.cam_ids[camera]
        return self.data.cam_xpos[i].copy(), self.data.cam_xmat[i].reshape(3, 3).copy()

    def camera_fovy(self, camera: str) -> float:
        return float(self.model.cam_fovy[self.cam_ids[camera]])

    def camera_flipped(self, camera: str) -> bool:
        """True when the camera's up axis points down in the world: its image is rotated 180°."""
        _, mat = self.camera_pose(camera)
        return bool(mat[2, 1] < 0)

    def _render(self, camera: str) -> np.ndarray:
        self.renderer.update_scene(self.data, camera=camera, scene_option=self.scene_option)
        img = self.renderer.render()
        if self.camera_flipped(camera):
            img = img[::-1, ::-1]
        return np.ascontiguousarray(img)

    def render_rgb(self, camera: str) -> np.ndarray:
        """(H W 3) uint8, upright."""
        return self._render(camera)

    def render_depth_segmentation(self, camera: str) -> tuple[np.ndarray, np.ndarray]:
        """Depth along the view axis in metres (H W) float32 and body id per pixel (H W) int16
        (-1 where no geom is hit)."""
        depth, body = depth_and_bodies(self.renderer, self.model, self.data, camera, self.scene_option)
        if self.camera_flipped(camera):
            depth, body = np.ascontiguousarray(depth[::-1, ::-1]), np.ascontiguousarray(body[::-1, ::-1])
        return depth, body

    def body_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Every body's world position (b 3) and rotation matrix (b 3 3)."""
        return self.data.xpos.copy(), self.data.xmat.reshape(-1, 3, 3).copy()

    def close(self) -> None:
        try:
            self.renderer.close()
        finally:
            self.env.close()
