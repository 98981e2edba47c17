"""Batched closed-loop rollouts: many environments, one policy call per control step.

Shape legend: b - environments (episodes stepped together), H W - image size, d - proprio dim,
a - action dim.

An episode is an ``EpisodeSpec`` (``policy.episodes``: simulator, task, cameras, seed or init
state); ``VecEnv`` runs a list of them at once, spread over ``num_workers`` processes (each owns
several environments and renders its own cameras, talking to the main process through a pipe), or in
the main process with ``num_workers = 0``. Each control step: the main process calls the policy once
for all environments, sends each worker its rows of actions, and gets back every environment's next
observation. An episode ends at its first success (``info['success']``, reported by the simulator
wrapper's ``step``) or when its simulator-step budget is spent; finished environments are neither
stepped nor rendered again, their last observation is repeated.

The simulators plug in through ``make_episode_env(spec)`` (Meta-World here, LIBERO in
``policy.libero_eval``): an object with ``reset() -> obs``, ``step(action) -> (obs, success, done)``
and ``close()``, where ``obs`` is one environment's ``{"images": {name: (H W 3)}, "proprio": (d),
"expert_action": (a) or absent}``.
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import os
import traceback
from typing import Any

import numpy as np

from policy.episodes import EpisodeSpec


class MetaWorldEpisode:
    """A Meta-World episode for the rollout loop (``amplify_wm.sim.metaworld_env.MetaWorldEnv``)."""

    def __init__(self, spec: EpisodeSpec):
        from amplify_wm.sim.metaworld_env import MetaWorldEnv

        self.spec = spec
        self.env = MetaWorldEnv(
            spec.task,
            cameras=tuple(dict.fromkeys(spec.cameras)),
            image_size=spec.image_size,
            frame_stride=spec.frame_stride,
            seed=spec.seed,
        )
        self.instruction = self.env.instruction

    def _obs(self, raw: np.ndarray) -> dict:
        if self.spec.render:
            rendered = {c: self.env.render_rgb(c) for c in dict.fromkeys(self.spec.cameras)}
        else:  # nothing reads the images (the expert outside the video): one black frame, not rendered
            black = np.zeros((*self.spec.image_size, 3), dtype=np.uint8)
            rendered = dict.fromkeys(self.spec.cameras, black)
        obs = {
            "images": {name: rendered[c] for c, name in zip(self.spec.cameras, self.spec.obs_names)},
            "proprio": self.env.proprio(raw),
        }
        if self.spec.expert:
            obs["expert_action"] = self.env.expert_action()
        return obs

    def reset(self) -> dict:
        return self._obs(self.env.reset(self.spec.seed))

    def step(self, action: np.ndarray) -> tuple[dict, bool, bool]:
        raw, success, done = self.env.step(np.asarray(action, dtype=np.float64))
        return self._obs(raw), success, done

    def close(self) -> None:
        self.env.close()


def make_episode_env(spec: EpisodeSpec):
    if spec.suite == "metaworld":
        return MetaWorldEpisode(spec)
    if spec.suite == "libero":
        from policy.libero_eval import LiberoEpisode

        return LiberoEpisode(spec)
    raise ValueError(f"unknown simulator suite {spec.suite!r}")


class EnvGroup:
    """The environments one process owns, stepped in turn."""

    def __init__(self, specs: list[EpisodeSpec]):
        self.envs = []
        try:
            for s in specs:
                self.envs.append(make_episode_env(s))
        except BaseException:
            self.close()
            raise
        self.specs = specs
        self.steps = np.zeros(len(specs), dtype=np.int64)  # simulator steps taken
        self.finished = np.zeros(len(specs), dtype=bool)
        self.last: list[dict] = []

    def instructions(self) -> list[str]:
        return [e.instruction for e in self.envs]

    def reset(self) -> list[dict]:
        self.steps[:] = 0
        self.finished[:] = False
        self.last = [e.reset() for e in self.envs]
        return self.last

    def step(self, actions: np.ndarray) -> tuple[list[dict], np.ndarray, np.ndarray]:
        """Step every unfinished environment; returns (obs, success, finished) for all of them."""
        success = np.zeros(len(self.envs), dtype=bool)
        for i, env in enumerate(self.envs):
            if self.finished[i]:
                continue
            obs, ok, done = env.step(actions[i])
            self.steps[i] += self.specs[i].frame_stride
            self.last[i] = obs
            success[i] = ok
            if ok or done or self.steps[i] + self.specs[i].frame_stride > self.specs[i].max_env_steps:
                self.finished[i] = True
        return self.last, success, self.finished.copy()

    def close(self) -> None:
        for e in self.envs:
            e.close()
        self.envs = []


def _worker(conn, specs: list[EpisodeSpec]) -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    group = None
    try:
        group = EnvGroup(specs)
        conn.send(("ok", group.instructions()))
        while True:
            cmd, arg = conn.recv()
            if cmd == "reset":
                conn.send(("ok", group.reset()))
            elif cmd == "step":
                conn.send(("ok", group.step(arg)))
            elif cmd == "close":
                break
    except (EOFError, KeyboardInterrupt):
        pass
    except BaseException as err:  # report it to the main process, which raises it
        try:
            conn.send(("error", (err, traceback.format_exc())))
        except Exception:
            conn.send(("error", (RuntimeError(str(err)), traceback.format_exc())))
    finally:
        if group is not None:
            group.close()
        conn.close()


def _stack(obs: list[dict]) -> dict:
    out = {
        "images": {k: np.stack([o["images"][k] for o in obs]) for k in obs[0]["images"]},
        "proprio": np.stack([o["proprio"] for o in obs]).astype(np.float32),
    }
    if "expert_action" in obs[0]:
        out["expert_action"] = np.stack([o["expert_action"] for o in obs])
    return out


class VecEnv:
    """``specs`` stepped together: in-process (``num_workers`` 0) or split over worker processes."""

    def __init__(self, specs: list[EpisodeSpec], num_workers: int = 2):
        if not specs:
            raise ValueError("VecEnv needs at least one episode")
        self.specs = list(specs)
        self.num_workers = min(int(num_workers), len(specs))
        self.group = None
        self.workers: list[tuple[Any, Any, slice]] = []
        if self.num_workers <= 0:
            self.group = EnvGroup(self.specs)
            self.instructions = self.group.instructions()
            return
        ctx = mp.get_context("spawn")  # fresh GL contexts per worker
        bounds = np.linspace(0, len(specs), self.num_workers + 1).round().astype(int)
        try:
            for w in range(self.num_workers):
                rows = slice(int(bounds[w]), int(bounds[w + 1]))
                parent, child = ctx.Pipe()
                proc = ctx.Process(target=_worker, args=(child, self.specs[rows]), daemon=True)
                proc.start()
                child.close()
                self.workers.append((proc, parent, rows))
            self.instructions = [i for part in self._gather() for i in part]
        except BaseException:
            self.close()
            raise

    def _gather(self) -> list:
        out = []
        for proc, conn, _ in self.workers:
            try:
                status, payload = conn.recv()
            except EOFError as err:
                raise RuntimeError(f"rollout worker {proc.pid} died (exit code {proc.exitcode})") from err
            if status == "error":
                err, tb = payload
                if isinstance(err, Exception):
                    err.add_note(f"in rollout worker {proc.pid}:\n{tb}")  # the message stays one line
                    raise err
                raise RuntimeError(f"rollout worker {proc.pid} failed:\n{tb}")
            out.append(payload)
        return out

    def reset(self) -> dict:
        if self.group is not None:
            return _stack(self.group.reset())
        for _, conn, _ in self.workers:
            conn.send(("reset", None))
        return _stack([o for part in self._gather() for o in part])

    def step(self, actions: np.ndarray) -> tuple[dict, np.ndarray, np.ndarray]:
        """actions (b a) -> (obs, success (b,), finished (b,))."""
        actions = np.asarray(actions, dtype=np.float64)
        if actions.ndim != 2 or actions.shape[0] != len(self.specs):
            raise ValueError(f"actions must be ({len(self.specs)}, action_dim), got {actions.shape}")
        if not np.isfinite(actions).all():
            raise ValueError("the policy returned NaN/inf actions")
        if self.group is not None:
            obs, success, finished = self.group.step(actions)
            return _stack(obs), success, finished
        for _, conn, rows in self.workers:
            conn.send(("step", actions[rows]))
        parts = self._gather()
        obs = [o for p in parts for o in p[0]]
        return _stack(obs), np.concatenate([p[1] for p in parts]), np.concatenate([p[2] for p in parts])

    def close(self) -> None:
        if self.group is not None:
            self.group.close()
            self.group = None
        for proc, conn, _ in self.workers:
            try:
                conn.send(("close", None))
            except (BrokenPipeError, OSError):
                pass
        for proc, conn, _ in self.workers:
            proc.join(timeout=10)
            if proc.is_alive():
                proc.terminate()
                proc.join(timeout=5)
            conn.close()
        self.workers = []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class ExpertPolicy:
    """The simulator's scripted expert through the same loop (``policy: expert``): it returns the
    expert action each observation carries (``EpisodeSpec.expert``)."""

    cameras = None  # renders whatever the evaluation asks for (only the video uses the frames)
    chunk_size = 1
    last_tracks = None

    def reset(self, n_envs: int | None = None, mask=None) -> None:
        pass

    def select_action(self, obs: dict):
        if "expert_action" not in obs:
            raise ValueError("the expert policy needs 'expert_action' in the observation (EpisodeSpec.expert)")
        return np.asarray(obs["expert_action"], dtype=np.float32)


@dataclasses.dataclass
class EpisodeRecord:
    """What one rolled-out episode gives: success, when, and (for the video) its frames and tracks."""

    spec: EpisodeSpec
    success: bool
    success_step: int | None  # control step after which the simulator first reported success
    env_steps: int  # simulator steps taken
    frames: list | None = None  # (H W 3) uint8 of the first camera, one per control step
    tracks: list | None = None  # (t n 2) predicted tracks of the first view, one per control step (or None)


def _control_loop(policy, envs, specs, obs, max_steps, done, success_step, env_steps, frames, tracks, bar) -> None:
    """Control steps until every episode is done or ``max_steps``: one batched policy call, the recorded
    episodes' frames and drawn tracks kept, the unfinished environments stepped; the arrays in place."""
    import torch

    strides = np.array([s.frame_stride for s in specs])
    for t in range(max_steps):
        # 2. One policy call for all environments.
        action = policy.select_action(obs)
        action = action.detach().cpu().numpy() if isinstance(action, torch.Tensor) else np.asarray(action)
        for i in range(len(frames)):
            if not done[i]:
                frames[i].append(obs["images"][specs[i].obs_names[0]][i])
                lt = policy.last_tracks
                tracks[i].append(None if lt is None else lt[i, 0])
        # 3. Step the unfinished environments (finished ones are left alone by the workers).
        obs, success, finished = envs.step(action)
        obs["instruction"] = list(envs.instructions)
        newly = success & (success_step < 0)
        success_step[newly] = t + 1
        env_steps[~done] += strides[~done]
        done |= finished
        bar.update(1)
        if done.all():
            break


def rollout(
    policy,
    specs: list[EpisodeSpec],
    num_workers: int = 2,
    record: int = 0,
    progress: bool = False,
    timing: dict | None = None,
) -> list[EpisodeRecord]:
    """Roll out ``specs`` together with one batched ``policy.select_action`` per control step.

    ``record`` = how many of the first episodes keep frames (and predicted tracks) for a video;
    ``timing``, when given, gets ``setup_s`` (workers and environments made) and ``loop_s`` added.
    """
    import time

    from tqdm import tqdm

    t0 = time.perf_counter()

    max_steps = max(s.max_env_steps // s.frame_stride for s in specs)
    with VecEnv(specs, num_workers) as envs:
        # 1. Reset every environment and the policy's per-environment state.
        t1 = time.perf_counter()
        obs = envs.reset()
        obs["instruction"] = list(envs.instructions)
        b = len(specs)
        policy.reset(b)
        if hasattr(policy, "track_rows"):  # decode only the plans that are drawn
            policy.track_rows = min(record, b)
        done = np.zeros(b, dtype=bool)
        success_step = np.full(b, -1, dtype=np.int64)
        env_steps = np.zeros(b, dtype=np.int64)
        frames = [[] for _ in range(min(record, b))]
        tracks = [[] for _ in range(min(record, b))]
        bar = tqdm(
            total=max_steps, desc=f"{specs[0].task} ({b} episodes)", unit="step", disable=not progress, leave=False
        )
        try:
            _control_loop(policy, envs, specs, obs, max_steps, done, success_step, env_steps, frames, tracks, bar)
        finally:
            bar.close()
        if timing is not None:
            timing["setup_s"] = timing.get("setup_s", 0.0) + t1 - t0
            timing["loop_s"] = timing.get("loop_s", 0.0) + time.perf_counter() - t1
    return [
        EpisodeRecord(
            spec=s,
            success=bool(success_step[i] >= 0),
            success_step=int(success_step[i]) if success_step[i] >= 0 else None,
            env_steps=int(env_steps[i]),
            frames=frames[i] if i < len(frames) else None,
            tracks=tracks[i] if i < len(tracks) else None,
        )
        for i, s in enumerate(specs)
    ]
