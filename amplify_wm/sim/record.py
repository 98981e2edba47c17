"""Record scripted-expert demonstrations in Meta-World (``amplify-wm data metaworld``).

Per task one HDF5 file ``<out_dir>/<task>.hdf5`` in the LIBERO / robomimic layout
(``amplify_wm.data.hdf5``), plus, per demo, the simulator state the ``sim`` tracker needs
(``data/demo_<i>/sim``: body poses, and per camera depth, body ids and pose; the layout is
``amplify_wm.data.hdf5.write_sim_group``'s).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import multiprocessing as mp
import queue as queue_mod
import time
from importlib import metadata
from pathlib import Path

import numpy as np
from tqdm import tqdm

from amplify_wm.config import atomic_write_text, save_config
from amplify_wm.data.hdf5 import (
    DEMO_FORMAT_VERSION,
    atomic_h5,
    open_h5,
    remove_stale_partials,
    write_frames,
    write_sim_group,
)
from amplify_wm.data.reader import DataError
from amplify_wm.sim.metaworld_env import AVDC_TASKS  # no mujoco import at module level

log = logging.getLogger(__name__)


@dataclasses.dataclass
class MetaWorldDataConfig:
    """``amplify-wm data metaworld``: scripted-expert demonstrations with ground-truth sim state."""

    out_dir: str = "data/metaworld"  # one <task>.hdf5 per task
    tasks: list[str] = dataclasses.field(default_factory=lambda: list(AVDC_TASKS))  # -v3 names without "-v3"
    episodes: int = 5  # successful episodes kept per task
    seed: int = 0  # episode k of task j is attempted with seed  seed * 100000 + j * 1000 + k
    max_attempts: int = 3  # per kept episode: give up on a task after episodes * max_attempts tries
    cameras: list[str] = dataclasses.field(default_factory=lambda: ["corner"])
    image_size: tuple[int, int] = (128, 128)  # (H, W) of stored frames
    # Env steps (80 Hz) per stored frame. 4 -> 20 Hz, so a 16-frame track window spans 0.8 s as
    # in the paper (LIBERO at 20 Hz, appendix "Preprocessing"). Each action is held for
    # frame_stride env steps, so frames, proprio and actions stay aligned.
    frame_stride: int = 4
    max_env_steps: int = 500  # Meta-World's episode limit
    post_success_frames: int = 4  # frames kept after the task first succeeds
    keep_failed: bool = False  # also store episodes the expert failed (attr success=False)
    # "Play" data: Gaussian noise of this standard deviation on every expert action (in the
    # action space's [-1, 1] units, then clipped), seeded by the episode's seed. The recorded
    # action is the one executed. 0 = the expert's own demonstrations.
    action_noise: float = 0.0
    # A task whose expert cannot reach `episodes` successes in episodes * max_attempts tries:
    # "error" stops the run with a one-line error; "skip" writes no task file, records the task's
    # tally in <out_dir>/expert_failed/<task>.json (a rerun with the same settings skips it too) and
    # goes on, for many-task datasets of "every task whose expert succeeds".
    expert_failures: str = "error"
    record_sim: bool = True  # store depth / segmentation / poses for the `sim` tracker
    workers: int = 2  # worker processes (one task at a time each)
    overwrite: bool = False  # regenerate task files that already exist

    def __post_init__(self):
        if self.episodes < 1:
            raise ValueError(f"episodes must be >= 1, got {self.episodes}")
        if self.frame_stride < 1:
            raise ValueError(f"frame_stride must be >= 1, got {self.frame_stride}")
        if min(self.image_size) < 16:
            raise ValueError(f"image_size must be at least 16x16, got {self.image_size}")
        if not self.tasks:
            raise ValueError("tasks must not be empty")
        if not self.cameras:
            raise ValueError("cameras must not be empty")
        if len(set(self.tasks)) != len(self.tasks):
            raise ValueError(f"tasks has duplicates: {self.tasks}")
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {self.workers}")
        if self.expert_failures not in ("error", "skip"):
            raise ValueError(f"expert_failures must be 'error' or 'skip', got {self.expert_failures!r}")
        if not self.action_noise >= 0:
            raise ValueError(f"action_noise must be >= 0, got {self.action_noise}")
        if self.max_attempts < 1:
            raise ValueError(f"max_attempts must be >= 1, got {self.max_attempts}")


def simulator_versions() -> dict[str, str]:
    out = {}
    for pkg in ("mujoco", "metaworld", "gymnasium"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "absent"
    return out


CAMERA_SIM_KEYS = ("depth", "body_id", "cam_pos", "cam_mat")


def record_episode(env, seed: int, cfg: MetaWorldDataConfig) -> dict:
    """Run the scripted expert for one seeded episode; returns arrays in memory."""
    obs = env.reset(seed)
    noise = np.random.default_rng([seed, 1]) if cfg.action_noise else None  # its own stream per episode
    rec = {key: {c: [] for c in cfg.cameras} for key in ("frames", *CAMERA_SIM_KEYS)} | {"xpos": [], "xmat": []}
    proprio, actions = [], []
    success_at = None
    steps = 0
    while True:
        # 1. Observe frame t.
        _observe(env, cfg, rec)
        proprio.append(env.proprio(obs))
        # 2. The expert's action at frame t (recorded for the last frame too, not executed).
        action = env.expert_action()
        if noise is not None:
            action = np.clip(action + noise.normal(0.0, cfg.action_noise, action.shape), -1.0, 1.0).astype(np.float32)
        actions.append(action)
        t = len(actions) - 1
        if success_at is not None and t - success_at >= cfg.post_success_frames:
            break
        if steps + cfg.frame_stride > cfg.max_env_steps:
            break
        # 3. Hold it for frame_stride simulator steps.
        obs, success, done = env.step(action)
        steps += cfg.frame_stride
        if success and success_at is None:
            success_at = t + 1
        if done:
            break
    out = {
        "seed": seed,
        "success": success_at is not None,
        "env_steps": steps,
        "frames": {c: np.stack(v) for c, v in rec["frames"].items()},
        "proprio": np.stack(proprio).astype(np.float32),
        "actions": np.stack(actions).astype(np.float32),
    }
    if cfg.record_sim:
        out["sim"] = _sim_arrays(env, cfg, rec)
    return out


def _observe(env, cfg: MetaWorldDataConfig, rec: dict) -> None:
    """Frame t of every camera into ``rec``; with ``record_sim`` also its depth, segmentation and pose,
    and every body's pose."""
    for c in cfg.cameras:
        rec["frames"][c].append(env.render_rgb(c))
        if cfg.record_sim:
            d, b = env.render_depth_segmentation(c)
            p, m = env.camera_pose(c)
            for key, value in zip(CAMERA_SIM_KEYS, (d, b, p, m)):
                rec[key][c].append(value)
    if cfg.record_sim:
        bp, bm = env.body_poses()
        rec["xpos"].append(bp)
        rec["xmat"].append(bm)


def _sim_arrays(env, cfg: MetaWorldDataConfig, rec: dict) -> dict:
    """The recorded simulator state as the ``sim`` group's arrays."""
    cameras = {
        c: {key: np.stack(rec[key][c]) for key in CAMERA_SIM_KEYS}
        | {"fovy": env.camera_fovy(c), "flipped": env.camera_flipped(c)}
        for c in cfg.cameras
    }
    return {"body_xpos": np.stack(rec["xpos"]), "body_xmat": np.stack(rec["xmat"]), "cameras": cameras}


def _write_demo(group, ep: dict, cfg: MetaWorldDataConfig) -> None:
    group.attrs["seed"] = ep["seed"]
    group.attrs["success"] = ep["success"]
    group.attrs["num_samples"] = len(ep["actions"])
    group.attrs["env_steps"] = ep["env_steps"]
    obs = group.create_group("obs")
    write_frames(obs, ep["frames"])
    obs.create_dataset("proprio", data=ep["proprio"])
    group.create_dataset("actions", data=ep["actions"])
    if "sim" in ep:
        write_sim_group(group, ep["sim"])


def _task_file_matches(path: Path, cfg: MetaWorldDataConfig) -> bool:
    """True when ``path`` is a complete task file made with the same settings."""
    with open_h5(path) as f:
        if "data" not in f:
            return False
        a = f["data"].attrs
        return (
            int(a.get("num_demos", -1)) >= cfg.episodes
            and list(map(str, a.get("cameras", []))) == list(cfg.cameras)
            and tuple(int(x) for x in a.get("image_size", ())) == tuple(cfg.image_size)
            and int(a.get("frame_stride", -1)) == cfg.frame_stride
            and bool(a.get("has_sim", False)) >= cfg.record_sim
            and float(a.get("action_noise", 0.0)) == cfg.action_noise
        )


class _ExpertFailed(Exception):
    """A task's expert fell short with ``expert_failures: skip`` (caught in ``generate_task``)."""


def _failure_path(cfg: MetaWorldDataConfig, task: str) -> Path:
    return Path(cfg.out_dir) / "expert_failed" / f"{task}.json"


def _failure_settings(cfg: MetaWorldDataConfig, task_index: int) -> dict:
    """What decides whether the expert reaches ``episodes`` successes: its seeds and episode rules."""
    return {
        "task_index": task_index,
        "seed": cfg.seed,
        "episodes": cfg.episodes,
        "max_attempts": cfg.max_attempts,
        "frame_stride": cfg.frame_stride,
        "max_env_steps": cfg.max_env_steps,
        "action_noise": cfg.action_noise,
    }


def read_expert_failure(cfg: MetaWorldDataConfig, task: str, task_index: int) -> dict | None:
    """The record of an earlier run in which ``task``'s expert fell short with these settings, or None."""
    path = _failure_path(cfg, task)
    try:
        rec = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return rec if rec.get("settings") == _failure_settings(cfg, task_index) else None


def record_demos(data, episodes: int, tries: int, attempt, write, keep_failed: bool = False, progress=None):
    """Episodes ``attempt(k) -> (episode, meta)`` for k = 0, 1, ... until ``episodes`` are kept or can no
    longer be within ``tries``; each kept one (a success, or any with ``keep_failed``) written as
    ``data/demo_<i>`` by ``write(group, episode, meta)``. Returns (attempts, successes, kept)."""
    attempts = successes = kept = 0
    for k in range(tries):
        if kept >= episodes or kept + (tries - k) < episodes:  # done, or out of reach
            break
        ep, meta = attempt(k)
        attempts += 1
        successes += bool(ep["success"])
        if ep["success"] or keep_failed:
            write(data.create_group(f"demo_{kept}"), ep, meta)
            kept += 1
            if progress is not None:
                progress.put(1)
    return attempts, successes, kept


def _task_attrs(env, cfg: MetaWorldDataConfig, task: str, kept: int, attempts: int, successes: int) -> dict:
    """A task file's ``data`` attributes: what it holds, how it was made, and the expert's tally."""
    from amplify_wm.sim.metaworld_env import CONTROL_HZ_SIM

    return dict(
        suite="metaworld",
        task=task,
        instruction=env.instruction,
        fps=CONTROL_HZ_SIM / cfg.frame_stride,
        frame_stride=cfg.frame_stride,
        cameras=list(cfg.cameras),
        image_size=list(cfg.image_size),
        num_demos=kept,
        has_sim=cfg.record_sim,
        format_version=DEMO_FORMAT_VERSION,
        simulator_versions=json.dumps(simulator_versions()),
        expert_attempts=attempts,
        expert_successes=successes,
        action_noise=cfg.action_noise,
    )


def _record_shortfall(cfg: MetaWorldDataConfig, task: str, task_index: int, attempts: int, successes: int) -> None:
    """The tally of a task whose expert fell short, so a rerun with the same settings skips it."""
    rec = {"task": task, "attempts": attempts, "successes": successes, "settings": _failure_settings(cfg, task_index)}
    _failure_path(cfg, task).parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(_failure_path(cfg, task), json.dumps(rec, indent=2))


def generate_task(task: str, task_index: int, cfg: MetaWorldDataConfig, progress=None) -> dict:
    """Record ``cfg.episodes`` episodes of one task into ``<out_dir>/<task>.hdf5`` atomically."""
    from amplify_wm.sim.metaworld_env import MetaWorldEnv

    path = Path(cfg.out_dir) / f"{task}.hdf5"
    env = MetaWorldEnv(task, cameras=cfg.cameras, image_size=cfg.image_size, frame_stride=cfg.frame_stride)
    attempts, successes, kept, t0 = 0, 0, 0, time.perf_counter()
    tries = cfg.episodes * cfg.max_attempts
    try:
        with atomic_h5(path) as f:
            data = f.create_group("data")
            attempts, successes, kept = record_demos(
                data,
                cfg.episodes,
                tries,
                lambda k: (record_episode(env, cfg.seed * 100000 + task_index * 1000 + k, cfg), cfg),
                _write_demo,
                keep_failed=cfg.keep_failed,
                progress=progress,
            )
            if kept < cfg.episodes:
                msg = (
                    f"{task}: the scripted expert succeeded in only {successes} of {attempts} attempts, "
                    f"short of {cfg.episodes} demos; raise max_attempts (now {cfg.max_attempts}), set "
                    "keep_failed, or set expert_failures: skip"
                )
                raise (_ExpertFailed if cfg.expert_failures == "skip" else DataError)(msg)
            data.attrs.update(_task_attrs(env, cfg, task, kept, attempts, successes))
        _failure_path(cfg, task).unlink(missing_ok=True)  # an earlier shortfall's record, now out of date
    except _ExpertFailed as err:  # the partial file is gone (atomic_h5); its tally is kept
        log.warning("%s: skipped (expert_failures: skip)", err)
        kept = 0
        _record_shortfall(cfg, task, task_index, attempts, successes)
    finally:
        env.close()
    return {
        "task": task,
        "attempts": attempts,
        "successes": successes,
        "success_rate": successes / max(attempts, 1),
        "kept": kept,
        **({"expert_failed": True} if kept < cfg.episodes else {}),
        "seconds": time.perf_counter() - t0,
    }


def _worker(args):
    task, j, cfg, queue = args
    import torch

    torch.set_num_threads(1)
    return generate_task(task, j, cfg, queue)


def split_finished(items: list, name_of, path_of, matches, overwrite: bool) -> tuple[list, list[str]]:
    """(items still to record, names of those skipped): a task whose file exists is skipped when
    ``matches(path)`` (made with the same settings) and refused otherwise, unless ``overwrite``.
    The one resume rule of the demo generators (``data metaworld``, ``data libero``)."""
    todo, skipped = [], []
    for item in items:
        path = path_of(item)
        if path.exists() and not overwrite:
            if not matches(path):
                raise DataError(f"{path} exists but was made with other settings; pass --overwrite true to regenerate")
            skipped.append(name_of(item))
            continue
        todo.append(item)
    if skipped:
        log.info("skipping %d finished task file(s): %s", len(skipped), ", ".join(skipped))
    return todo, skipped


def generation_report(
    results: list[dict], skipped: dict[str, Path], seconds: float, failed: dict | None = None, **head
) -> dict:
    """The report of a generation run over every task file, not only this run's: a task skipped
    as finished is reported from its file's own record (``expert_attempts``, ``expert_successes``,
    ``num_demos``), so a rerun never loses what an earlier run measured; ``failed`` holds the
    records of tasks an earlier run skipped because their expert fell short."""
    tasks = {r["task"]: {**r, "recorded": "now"} for r in results}
    for name, rec in (failed or {}).items():
        tasks[name] = {
            "task": name,
            "attempts": rec["attempts"],
            "successes": rec["successes"],
            "success_rate": rec["successes"] / max(rec["attempts"], 1),
            "kept": 0,
            "expert_failed": True,
            "recorded": "earlier",
        }
    for name, path in skipped.items():
        with open_h5(path) as f:
            attrs = f["data"].attrs
            attempts, succ = int(attrs["expert_attempts"]), int(attrs["expert_successes"])
            tasks[name] = {
                "task": name,
                "attempts": attempts,
                "successes": succ,
                "success_rate": succ / max(attempts, 1),
                "kept": int(attrs["num_demos"]),
                "recorded": "earlier",
            }
    attempts = sum(t["attempts"] for t in tasks.values())
    kept_now = sum(r["kept"] for r in results)
    return {
        **head,
        "tasks": tasks,
        "skipped": list(skipped),
        "expert_failed": sorted(t["task"] for t in tasks.values() if t.get("expert_failed")),
        "expert_success_rate": sum(t["successes"] for t in tasks.values()) / attempts if attempts else None,
        "episodes": sum(t["kept"] for t in tasks.values()),
        "episodes_recorded": kept_now,
        "seconds": seconds,
        "episodes_per_second": kept_now / seconds if results and seconds > 0 else None,
    }


def generate_dataset(cfg: MetaWorldDataConfig) -> dict:
    """Record every task (skipping finished task files), report the expert's success rate."""
    from amplify_wm.sim.metaworld_env import check_cameras

    check_cameras(cfg.tasks, cfg.cameras)  # tasks and cameras, before any file or worker
    out = Path(cfg.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    remove_stale_partials(out)

    items, failed = [(task, j) for j, task in enumerate(cfg.tasks)], {}
    if cfg.expert_failures == "skip" and not cfg.overwrite:  # tasks an earlier run found out of the expert's reach
        failed = {t: rec for t, j in items if (rec := read_expert_failure(cfg, t, j)) is not None}
        items = [(t, j) for t, j in items if t not in failed]
        if failed:
            log.info("skipping %d task(s) whose expert fell short before: %s", len(failed), ", ".join(failed))
    todo, skipped = split_finished(
        items,
        lambda item: item[0],
        lambda item: out / f"{item[0]}.hdf5",
        lambda path: _task_file_matches(path, cfg),
        cfg.overwrite,
    )
    save_config(cfg, out / "data_config.yaml")  # after the check: a refused run keeps the old one

    t0 = time.perf_counter()
    bar = tqdm(total=len(todo) * cfg.episodes, desc="episodes", unit="ep", dynamic_ncols=True)
    try:  # closed before any error is printed, so the error is the last line
        results = _generate(todo, cfg, bar)
    finally:
        bar.close()
    report = generation_report(
        results, {name: out / f"{name}.hdf5" for name in skipped}, time.perf_counter() - t0, failed
    )
    atomic_write_text(out / "generation_report.json", json.dumps(report, indent=2))
    return report


def _generate(todo, cfg, bar, run_one=generate_task, worker=_worker) -> list[dict]:
    """Record every (task, index) of ``todo``, in-process or on spawned workers, updating ``bar``.

    ``run_one(task, index, cfg, queue)`` records one task file (in this process); ``worker`` does the
    same from one tuple in a spawned worker (Meta-World's here, LIBERO's in ``sim.libero_record``)."""
    results = []
    if cfg.workers == 1 or len(todo) <= 1:
        queue = queue_mod.SimpleQueue()  # in-process: no helper process needed
        for task, j in todo:
            results.append(run_one(task, j, cfg, queue))
            bar.update(_drain(queue))
    else:
        ctx = mp.get_context("spawn")  # fresh GL contexts per worker
        with ctx.Manager() as manager, ctx.Pool(min(cfg.workers, len(todo))) as pool:
            queue = manager.Queue()
            pending = pool.map_async(worker, [(task, j, cfg, queue) for task, j in todo])
            while not pending.ready():
                pending.wait(0.5)
                if n := _drain(queue):  # update(0) would redraw the bar for nothing
                    bar.update(n)
            results = pending.get()
            bar.update(_drain(queue))
    return results


def _drain(queue) -> int:
    n = 0
    while not queue.empty():
        n += queue.get()
    return n
