"""``amplify-wm eval policy``: closed-loop success in simulation, per task, batched and resumable.

Protocol (Meta-World, AVDC's, as the paper's Meta-World results): each task is rolled out from
``seeds`` seeds per camera, at most ``max_env_steps`` = 500 simulator steps (= 125 policy steps
at ``frame_stride`` 4: the policy acts at 20 Hz and each action is held 4 simulator steps, as in
the data), success = the simulator's ``info['success']`` at any step (the episode ends there).

Seeds: episode k of task j (j = the task's index among all Meta-World ``-v3`` tasks, sorted, so a
task's seeds do not depend on which other tasks are evaluated) uses
``seed_base * 100000 + j * 1000 + k``; the same seeds for every camera. Training data is recorded
with seed bases 0, 1, 7 (configs/data/); evaluation bases are >= 9, and the training data's
recorded seeds (``training_data`` plus the datasets the bundle's models record) are checked:
an overlap is refused.

All episodes of a task (every camera x seed) step together, one batched policy call per control
step, spread over ``num_workers`` processes (``policy.rollouts``). Per task a JSON (reused when
the same config evaluated it before: resumable) and a video grid of its first episodes with the
policy's predicted tracks; then ``results.json`` with per-task and mean success, standard errors.

LIBERO (``simulator: libero``, ``configs/eval/libero.yaml``; needs the ``libero`` package and its
assets, the `libero` extra): the same loop over the ``libero`` section's suite and tasks, each episode starting from
one of LIBERO's fixed init states (``policy.libero_eval``), at most its ``max_env_steps`` (the paper's 500)
control steps, on the policy's own cameras, one action per control step (``frame_stride`` 1, 20
Hz). Whether LIBERO and its asset folders are here is checked before the policy loads. The
Meta-World fields (``tasks``, ``cameras``, ``seeds``, ``seed_base``, ``max_env_steps``,
``training_data``) are not used there: a LIBERO config that sets ``cameras`` is refused.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
import time
from pathlib import Path

import numpy as np

from amplify_wm.config import ConfigError, atomic_write_text, save_config, to_dict
from amplify_wm.data.libero import LIBERO_FPS
from amplify_wm.data.reader import DataError
from amplify_wm.errors import InputNotFound
from amplify_wm.sim.metaworld_env import AVDC_TASKS
from policy.bundle import SIM_HZ
from policy.ensemble import ExecutionConfig
from policy.libero_eval import LiberoEvalConfig
from policy.rollouts import EpisodeRecord, EpisodeSpec, ExpertPolicy, rollout

log = logging.getLogger(__name__)

RESULTS_VERSION = 1
SEED_STRIDE_TASK = 1000  # seeds per task within a base
SEED_STRIDE_BASE = 100000  # as in amplify_wm.sim.record
MIN_EVAL_SEED_BASE = 9  # bases 0-8 are reserved for training / benchmark data (configs/data/)
SIMULATORS = {"metaworld": SIM_HZ, "libero": LIBERO_FPS}  # simulator steps per second (Meta-World 80, LIBERO 20)
DEFAULT_BATCH = {"metaworld": 64, "libero": 8}  # environments stepped together (memory: ~35 MB / ~0.75 GB each)


@dataclasses.dataclass
class EvalPolicyConfig:
    """``amplify-wm eval policy``: Meta-World (or LIBERO) rollouts of a policy bundle or the scripted expert."""

    policy: str = "expert"  # a policy bundle directory (`amplify-wm bundle policy`) or 'expert' (scripted)
    simulator: str = "metaworld"  # metaworld | libero (then the libero section; needs LIBERO and its assets)
    libero: LiberoEvalConfig | None = None  # simulator libero: suite, tasks, init states, 500 steps (default libero_10)
    tasks: list[str] = dataclasses.field(default_factory=lambda: list(AVDC_TASKS))
    # Cameras evaluated, each its own condition (AVDC: corner, corner2, corner3). A one-view policy
    # sees each camera in turn as its view; a multi-view policy needs null (= its own cameras).
    cameras: list[str] | None = dataclasses.field(default_factory=lambda: ["corner"])
    seeds: int = 25  # episodes per task and camera (AVDC: 25)
    seed_base: int = 9  # seeds seed_base * 100000 + task_index * 1000 + k; >= 9 (training uses 0-8)
    max_env_steps: int = 500  # simulator steps per episode (Meta-World's limit; 125 policy steps at stride 4)
    frame_stride: int = 4  # simulator steps per policy step; must equal the bundle's (the data's)
    image_size: tuple[int, int] | None = None  # default: the bundle's (expert: 128 x 128)
    # default: the bundle's (ACT ensembling, greedy plans); --execution.<key> starts from ExecutionConfig's defaults
    execution: ExecutionConfig | None = None
    training_data: list[str] = dataclasses.field(default_factory=list)  # datasets whose seeds must not be used
    num_workers: int = 2  # rollout processes (0 = in the main process)
    # Episodes stepped together, one batched policy call per control step (1 = one at a time).
    # With pack_tasks several tasks' episodes share a batch (whole tasks, up to batch_size episodes;
    # a larger task is split); without it each task is its own batch (kept as the throughput
    # benchmark's baseline, benchmarks/bench_eval.py). null = the simulator's: Meta-World 64 environments
    # (~35 MB each, plus one ~50 MB render context per task and worker), LIBERO 8 (~0.75 GB each;
    # measured by benchmarks/bench_eval_memory.py).
    batch_size: int | None = None
    pack_tasks: bool = True
    video: bool = True
    video_episodes: int = 4  # first episodes of each task drawn in its video grid
    video_format: str = "gif"  # gif | mp4 (mp4v, players only) | webm (VP8, browsers too)
    video_fps: float = 10.0
    video_scale: int = 2
    out_dir: str = "runs/eval_policy"
    overwrite: bool = False  # re-run tasks whose results exist for this config
    device: str = "auto"
    progress: bool = True

    def __post_init__(self):
        if self.simulator not in SIMULATORS:
            raise ValueError(f"simulator must be one of {sorted(SIMULATORS)}, got {self.simulator!r}")
        if self.simulator == "libero":
            self.libero = self.libero or LiberoEvalConfig()
            if self.cameras is not None:
                raise ValueError("LIBERO policies are evaluated on their own cameras: set cameras to null")
            if self.frame_stride != 1:
                raise ValueError(
                    f"LIBERO data holds one frame per control step: frame_stride must be 1, got {self.frame_stride}"
                )
            self.max_env_steps = self.libero.max_env_steps
        elif self.libero is not None:
            raise ValueError("the libero section is for simulator libero (this config evaluates in metaworld)")
        if not self.tasks:
            raise ValueError("tasks must not be empty")
        if len(set(self.tasks)) != len(self.tasks):
            raise ValueError(f"tasks has duplicates: {self.tasks}")
        if self.cameras is not None and (not self.cameras or len(set(self.cameras)) != len(self.cameras)):
            raise ValueError(f"cameras must be a non-empty list without duplicates (or null), got {self.cameras}")
        if not 1 <= self.seeds <= SEED_STRIDE_TASK:
            raise ValueError(f"seeds must be in [1, {SEED_STRIDE_TASK}], got {self.seeds}")
        if self.seed_base < MIN_EVAL_SEED_BASE:
            raise ValueError(
                f"seed_base {self.seed_base} is reserved for training data (bases 0-8, configs/data/); "
                f"evaluation seeds use bases >= {MIN_EVAL_SEED_BASE}"
            )
        if self.frame_stride < 1 or self.max_env_steps < self.frame_stride:
            raise ValueError(
                f"need frame_stride >= 1 and max_env_steps >= frame_stride, got {self.frame_stride}, "
                f"{self.max_env_steps}"
            )
        if self.num_workers < 0:
            raise ValueError(f"num_workers must be >= 0, got {self.num_workers}")
        if self.batch_size is not None and self.batch_size < 1:
            raise ValueError(f"batch_size must be >= 1 or null, got {self.batch_size}")
        if self.video_format not in ("gif", "mp4", "webm"):
            raise ValueError(f"video_format must be gif, mp4 or webm, got {self.video_format!r}")
        if self.video_episodes < 0 or self.video_scale < 1:
            raise ValueError("video_episodes must be >= 0 and video_scale >= 1")

    @property
    def batch_limit(self) -> int:
        """Episodes stepped together: ``batch_size``, or the simulator's default."""
        return self.batch_size or DEFAULT_BATCH[self.simulator]

    @property
    def policy_steps(self) -> int:
        return self.max_env_steps // self.frame_stride


# ---------------------------------------------------------------------- seeds
def task_index(task: str) -> int:
    from amplify_wm.sim.metaworld_env import available_tasks

    return available_tasks().index(task)


def episode_seeds(seed_base: int, task: str, n: int) -> list[int]:
    j = task_index(task)
    return [seed_base * SEED_STRIDE_BASE + j * SEED_STRIDE_TASK + k for k in range(n)]


def recorded_seeds(data_dir: str | Path) -> dict[int, str]:
    """Every demo seed recorded in a Meta-World dataset folder: seed -> '<file>:<demo>'."""
    from amplify_wm.data.hdf5 import open_h5

    root = Path(data_dir)
    if not root.exists():
        raise InputNotFound(f"training data not found: {root}")
    files = sorted(root.glob("*.hdf5")) if root.is_dir() else [root]
    if not files:
        raise DataError(f"{root} holds no .hdf5 task files, so its seeds cannot be checked")
    out = {}
    for path in files:
        with open_h5(path) as f:
            for name, demo in f.get("data", {}).items():
                if "seed" in demo.attrs:
                    out[int(demo.attrs["seed"])] = f"{path.name}:{name}"
    return out


def check_seed_overlap(seeds: dict[str, list[int]], datasets: list[str]) -> None:
    """Refuse evaluation seeds that any training dataset recorded."""
    for data in datasets:
        used = recorded_seeds(data)
        clash = sorted((s, task) for task, ss in seeds.items() for s in ss if s in used)
        if clash:
            s, task = clash[0]
            raise ConfigError(
                f"{len(clash)} evaluation seed(s) were training seeds of {data}, e.g. seed {s} "
                f"({task}) = {used[s]}; pick another seed_base (>= {MIN_EVAL_SEED_BASE})"
            )


def bundle_datasets(bundle: Path) -> list[str]:
    """The training datasets the bundle's models record (their config.json 'data.data'), where present."""
    out = []
    for stage in ("tokenizer", "forward", "inverse"):
        cfg = bundle / stage / "config.json"
        if cfg.is_file():
            data = (json.loads(cfg.read_text()).get("data") or {}).get("data")
            if data and data not in out:
                if Path(data).exists():
                    out.append(data)
                else:
                    log.warning(
                        "the %s model was trained on %s, which is not here: its seeds are not checked", stage, data
                    )
    return out


# ---------------------------------------------------------------------- statistics
def success_stats(successes: list[bool]) -> dict:
    """Success rate and its standard error sqrt(p (1 - p) / n)."""
    n = len(successes)
    p = sum(successes) / n if n else float("nan")
    return {"success_rate": p, "stderr": math.sqrt(p * (1 - p) / n) if n else float("nan"), "episodes": n}


def summarise(per_task: dict[str, dict]) -> dict:
    """Mean over tasks of the task success rates; its standard error from the tasks' (independent) ones."""
    rates = [r["success_rate"] for r in per_task.values()]
    ses = [r["stderr"] for r in per_task.values()]
    t = len(rates)
    cams: dict[str, list[bool]] = {}
    for r in per_task.values():
        for ep in r["episodes"]:
            cams.setdefault(ep["camera"], []).append(ep["success"])
    return {
        "mean_success": sum(rates) / t,
        "mean_stderr": math.sqrt(sum(s * s for s in ses)) / t,
        "episodes": sum(r["episodes_total"] for r in per_task.values()),
        "per_camera": {c: success_stats(v) for c, v in cams.items()},
    }


# ---------------------------------------------------------------------- the policy
def load_policy(cfg: EvalPolicyConfig):
    """The policy and a description that names it (for resuming and the results)."""
    if cfg.policy == "expert":
        from amplify_wm.sim.record import simulator_versions

        return ExpertPolicy(), {"policy": "expert", "simulator": simulator_versions()}
    from amplify_wm.training.runs import resolve_device
    from policy.bundle import read_bundle
    from policy.runtime import AmplifyPolicy

    path = Path(cfg.policy)
    if not path.exists():
        raise InputNotFound(f"policy bundle not found: {path} (or pass --policy expert)")
    desc = read_bundle(path)
    if desc["frame_stride"] != cfg.frame_stride:
        raise ConfigError(
            f"the bundle acts every {desc['frame_stride']} simulator steps (its data's frame_stride), "
            f"the evaluation every {cfg.frame_stride}: set --frame_stride {desc['frame_stride']}"
        )
    if cfg.image_size is not None and list(cfg.image_size) != list(desc["image_size"]):
        raise ConfigError(f"image_size {list(cfg.image_size)} differs from the bundle's {desc['image_size']}")
    sim_hz = float(desc.get("sim_hz", SIMULATORS["metaworld"]))  # bundles before sim_hz were Meta-World's
    if sim_hz != SIMULATORS[cfg.simulator]:
        raise ConfigError(
            f"the bundle's data ran at {sim_hz:g} simulator steps/s, {cfg.simulator} runs at "
            f"{SIMULATORS[cfg.simulator]:g}: re-bundle with --sim_hz {SIMULATORS[cfg.simulator]:g} "
            "if its data came from this simulator"
        )
    pol = AmplifyPolicy.from_pretrained(path, execution=cfg.execution, device=resolve_device(cfg.device))
    ident = {
        "policy": str(path.resolve()),
        "kind": desc["kind"],
        "stages": {k: v["fingerprint"] for k, v in desc["stages"].items()},
        "execution": to_dict(pol.execution),
    }
    return pol, ident


EXPERT_VIEW = "view"  # the name the expert's frames go by, whichever camera rendered them


def conditions(cfg: EvalPolicyConfig, policy) -> list[tuple[str, tuple[str, ...], tuple[str, ...]]]:
    """(label, simulator cameras, names the policy sees them by) per evaluated camera condition."""
    own = getattr(policy, "cameras", None)
    if own is None:  # the expert: frames only for the video, under one name so cameras batch together
        cams = cfg.cameras or ["corner"]
        return [(c, (c,), (EXPERT_VIEW,)) for c in cams]
    if cfg.cameras is None:
        return [("+".join(own), tuple(own), tuple(own))]
    if len(own) != 1:
        raise ConfigError(
            f"the policy takes {len(own)} views {own}: set cameras to null to evaluate it on its own "
            "cameras (per-camera conditions need a one-view policy)"
        )
    return [(c, (c,), (own[0],)) for c in cfg.cameras]


def check_inputs(cfg: EvalPolicyConfig, conds) -> None:
    """Unknown tasks or cameras fail before any rollout starts."""
    import mujoco

    from amplify_wm.sim.metaworld_env import check_tasks

    check_tasks(cfg.tasks)
    import warnings

    import gymnasium as gym
    import metaworld  # noqa: F401

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gym.make("Meta-World/MT1", env_name=f"{cfg.tasks[0]}-v3", seed=0)
    try:
        model = env.unwrapped.model
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
    finally:
        env.close()
    unknown = sorted({c for _, cams, _ in conds for c in cams} - set(names))
    if unknown:
        raise ConfigError(f"unknown camera(s) {unknown}; Meta-World cameras: {names}")


# ---------------------------------------------------------------------- one task
def task_key(ident: dict, cfg: EvalPolicyConfig, task: str, specs: list[EpisodeSpec]) -> str:
    """Names everything a task's result depends on: reused only when all of it is unchanged."""
    what = {
        "version": RESULTS_VERSION,
        "ident": ident,
        "task": task,
        "episodes": [(s.cameras, s.obs_names, s.seed) + ((s.extra,) if s.extra else ()) for s in specs],
        "max_env_steps": cfg.max_env_steps,
        "frame_stride": cfg.frame_stride,
        "image_size": list(specs[0].image_size),
    }
    return hashlib.sha256(json.dumps(what, sort_keys=True, default=str).encode()).hexdigest()[:16]


def task_specs(cfg: EvalPolicyConfig, task: str, conds, image_size, expert: bool) -> list[EpisodeSpec]:
    """Every camera condition x seed of ``task``. The expert renders only the episodes its video draws."""
    seeds = episode_seeds(cfg.seed_base, task, cfg.seeds)
    drawn = cfg.video_episodes if cfg.video else 0
    pairs = [(cams, names, s) for _, cams, names in conds for s in seeds]
    return [
        EpisodeSpec(
            "metaworld",
            task,
            cams,
            names,
            s,
            tuple(image_size),
            cfg.frame_stride,
            cfg.max_env_steps,
            expert,
            render=not expert or k < drawn,
        )
        for k, (cams, names, s) in enumerate(pairs)
    ]


@dataclasses.dataclass
class TaskEpisodes:
    """One task's episodes to roll out: ``labels[i]`` is the condition of ``specs[i]``."""

    task: str
    specs: list[EpisodeSpec]
    labels: list[str]
    key: str  # task_key: what its result depends on
    path: Path  # its result file


def pack_tasks(tasks: list[TaskEpisodes], cfg: EvalPolicyConfig) -> list[list[TaskEpisodes]]:
    """Whole tasks packed in order into batches of at most ``batch_size`` episodes (``pack_tasks``),
    or one task per batch; a task larger than ``batch_size`` is a batch of its own (split later)."""
    if not cfg.pack_tasks:
        return [[t] for t in tasks]
    limit = cfg.batch_limit
    groups: list[list[TaskEpisodes]] = []
    for t in tasks:
        if groups and sum(len(g.specs) for g in groups[-1]) + len(t.specs) <= limit:
            groups[-1].append(t)
        else:
            groups.append([t])
    return groups


def run_batch(policy, group: list[TaskEpisodes], cfg: EvalPolicyConfig) -> dict[str, list[EpisodeRecord]]:
    """Every episode of ``group``'s tasks, stepped together in chunks of ``batch_size``. The first
    ``video_episodes`` of each task keep their frames: they are put first, so each chunk records a
    leading block (``rollout(record=)``). Returns each task's records in its own order."""
    keep = cfg.video_episodes if cfg.video else 0
    order = [(g, i) for g, t in enumerate(group) for i in range(len(t.specs)) if i < keep]
    order += [(g, i) for g, t in enumerate(group) for i in range(len(t.specs)) if i >= keep]
    size = cfg.batch_limit
    records: dict[tuple[int, int], EpisodeRecord] = {}
    for start in range(0, len(order), size):
        part = order[start : start + size]
        recorded = sum(i < keep for _, i in part)
        out = rollout(
            policy, [group[g].specs[i] for g, i in part], cfg.num_workers, record=recorded, progress=cfg.progress
        )
        records.update(zip(part, out))
    return {t.task: [records[(g, i)] for i in range(len(t.specs))] for g, t in enumerate(group)}


def episode_video(records: list[EpisodeRecord], path: Path, image_size, fps: float, scale: int) -> Path:
    """A grid of episodes, predicted tracks drawn on each frame; a green / red border once an episode
    has succeeded / failed (then its last frame is held)."""
    import cv2

    from amplify_wm.tracks.viz import draw_tracks, write_video

    records = [r for r in records if r.frames]
    length = max(len(r.frames) for r in records)
    cols = math.ceil(math.sqrt(len(records)))
    rows = math.ceil(len(records) / cols)
    h, w = image_size[0] * scale, image_size[1] * scale
    video = np.zeros((length, rows * h, cols * w, 3), dtype=np.uint8)
    for e, r in enumerate(records):
        y, x = (e // cols) * h, (e % cols) * w
        for t in range(length):
            i = min(t, len(r.frames) - 1)
            tr = r.tracks[i] if r.tracks and r.tracks[i] is not None else None
            if tr is not None:
                panel = draw_tracks(r.frames[i], tr, image_size=image_size, hide_static=True, scale=scale)
            else:
                panel = np.repeat(np.repeat(r.frames[i], scale, 0), scale, 1)
            panel = np.ascontiguousarray(panel)
            if t >= len(r.frames) - 1:  # the episode is over
                colour = (0, 200, 0) if r.success else (220, 0, 0)
                cv2.rectangle(panel, (0, 0), (w - 1, h - 1), colour, max(2, scale))
            cv2.putText(
                panel,
                str(r.spec.seed),
                (3, 12 * scale // 2 + 4),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.3 * scale,
                (255, 255, 255),
                1,
                cv2.LINE_AA,
            )
            video[t, y : y + h, x : x + w] = panel
    return write_video(video, path, fps)


def reusable_result(t: TaskEpisodes, cfg: EvalPolicyConfig) -> dict | None:
    """A task's earlier result, when the same config produced it (and ``overwrite`` is off)."""
    if not t.path.is_file() or cfg.overwrite:
        return None
    try:
        old = json.loads(t.path.read_text())
    except json.JSONDecodeError:
        return None
    if old.get("key") != t.key:
        return None
    log.info("%s: reusing %s (same config)", t.task, t.path)
    return {**old, "reused": True}


def task_result(
    t: TaskEpisodes,
    records: list[EpisodeRecord],
    cfg: EvalPolicyConfig,
    image_size,
    out: Path,
    seconds: float,
    batch: list[str],
) -> dict:
    """One task's result (``batch``: the tasks rolled out with it in ``seconds``), written atomically."""
    episodes = [
        {
            "camera": label,
            "seed": r.spec.seed,
            "success": r.success,
            "success_step": r.success_step,
            "env_steps": r.env_steps,
        }
        for label, r in zip(t.labels, records)
    ]
    result = {
        "task": t.task,
        "key": t.key,
        **success_stats([e["success"] for e in episodes]),
        "episodes_total": len(episodes),
        "per_camera": {
            c: success_stats([e["success"] for e in episodes if e["camera"] == c]) for c in dict.fromkeys(t.labels)
        },
        "seconds": seconds,
        "batched_with": [b for b in batch if b != t.task],
        "episodes": episodes,
    }
    if cfg.video and cfg.video_episodes:
        vpath = out / "videos" / f"{t.task.replace('/', '_')}.{cfg.video_format}"
        result["video"] = str(
            episode_video(records[: cfg.video_episodes], vpath, image_size, cfg.video_fps, cfg.video_scale)
        )
    atomic_write_text(t.path, json.dumps(result, indent=2))
    return {**result, "reused": False}


def evaluate_tasks(policy, ident: dict, cfg: EvalPolicyConfig, plan: EvalPlan, image_size, out: Path) -> dict:
    """Every task of ``plan``: earlier results reused, the rest rolled out in packed batches, each
    task's result written as soon as its batch is done (so a stopped evaluation resumes there)."""
    tasks = [
        TaskEpisodes(
            task, specs, labels, task_key(ident, cfg, task, specs), out / "tasks" / f"{task.replace('/', '_')}.json"
        )
        for task, (specs, labels) in plan.tasks.items()
    ]
    per_task = {t.task: r for t in tasks if (r := reusable_result(t, cfg)) is not None}
    for group in pack_tasks([t for t in tasks if t.task not in per_task], cfg):
        t0 = time.perf_counter()
        records = run_batch(policy, group, cfg)
        seconds = time.perf_counter() - t0
        names = [t.task for t in group]
        for t in group:
            per_task[t.task] = r = task_result(t, records[t.task], cfg, image_size, out, seconds, names)
            log.info(
                "%s: success %.3f +- %.3f over %d episodes", t.task, r["success_rate"], r["stderr"], r["episodes_total"]
            )
    return {t.task: per_task[t.task] for t in tasks}


# ---------------------------------------------------------------------- the episodes per task
@dataclasses.dataclass
class EvalPlan:
    """What one evaluation rolls out: per task its episodes and their condition labels."""

    conditions: list[str]
    tasks: dict[str, tuple[list[EpisodeSpec], list[str]]]  # task -> (specs, labels)
    summary: dict  # the simulator's protocol fields for results.json


def metaworld_plan(cfg: EvalPolicyConfig, policy, image_size) -> EvalPlan:
    """AVDC's protocol: every task x camera condition x seed; seeds disjoint from the training data's."""
    conds = conditions(cfg, policy)
    check_inputs(cfg, conds)
    seeds = {t: episode_seeds(cfg.seed_base, t, cfg.seeds) for t in cfg.tasks}
    datasets = list(
        dict.fromkeys(cfg.training_data + (bundle_datasets(Path(cfg.policy)) if cfg.policy != "expert" else []))
    )
    check_seed_overlap(seeds, datasets)
    expert = isinstance(policy, ExpertPolicy)
    # task_specs runs conditions x seeds, so the labels repeat each condition seeds times
    tasks = {
        t: (task_specs(cfg, t, conds, image_size, expert), [c for c, _, _ in conds for _ in range(cfg.seeds)])
        for t in cfg.tasks
    }
    return EvalPlan(
        [c for c, _, _ in conds],
        tasks,
        {"seeds_per_camera": cfg.seeds, "seed_base": cfg.seed_base, "checked_training_data": datasets},
    )


def libero_plan(cfg: EvalPolicyConfig, policy, image_size) -> EvalPlan:
    """LIBERO's protocol: each task of the suite from its fixed init states, on the policy's cameras.
    The suite, task indices and init-state files are checked here, before any environment is made."""
    from policy.libero_eval import check_expert_task, episode_specs, load_init_states, pick_init_states, require_libero

    libero = require_libero()
    from libero.libero import benchmark

    expert = isinstance(policy, ExpertPolicy)  # the scripted pick-and-place expert, on the config's cameras
    cameras = list(cfg.libero.cameras) if expert else list(policy.cameras)
    try:
        lc = dataclasses.replace(cfg.libero, cameras=cameras, image_size=tuple(image_size))
    except ValueError as err:
        raise ConfigError(f"the policy's cameras {cameras} are not LIBERO's: {err}") from err
    suite = benchmark.get_benchmark_dict()[lc.suite]()
    indices = lc.tasks if lc.tasks is not None else list(range(suite.n_tasks))
    bad = [i for i in indices if not 0 <= i < suite.n_tasks]
    if bad:
        raise ConfigError(f"{lc.suite} has tasks 0-{suite.n_tasks - 1}; asked for {bad}")
    init_dir = Path(lc.init_states_dir or libero.get_libero_path("init_states"))
    orientation = (None if expert else policy.frame_orientation) or "flip_vertical"  # none recorded: the true view
    tasks = {}
    for i in indices:
        task = suite.get_task(i)
        if expert:
            check_expert_task(task)
        where = init_dir / task.problem_folder / task.init_states_file
        inits = pick_init_states(load_init_states(where), lc, str(where))
        specs = episode_specs(lc, i, inits, cameras, orientation, expert=expert)
        tasks[f"{lc.suite}/{task.name}"] = (specs, ["+".join(cameras)] * len(specs))
    return EvalPlan(
        ["+".join(cameras)],
        tasks,
        {
            "suite": lc.suite,
            "task_indices": indices,
            "episodes_per_task": lc.episodes,
            "first_init": lc.first_init,
            "settle_steps": lc.settle_steps,
            "frame_orientation": orientation,
        },
    )


# ---------------------------------------------------------------------- the command
def evaluate_policy(cfg: EvalPolicyConfig) -> dict:
    # 1. The simulator (LIBERO: its package and config, before any model loads), the policy, and
    #    the episodes of every task, checked before any rollout.
    if cfg.simulator == "libero":
        from policy.libero_eval import require_libero

        require_libero()
    policy, ident = load_policy(cfg)
    image_size = tuple(cfg.image_size or getattr(policy, "image_size", None) or (128, 128))
    plan = (libero_plan if cfg.simulator == "libero" else metaworld_plan)(cfg, policy, image_size)
    out = Path(cfg.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    save_config(cfg, out / "eval_config.yaml")
    # 2. Task by task (each resumable), then the summary.
    t0 = time.perf_counter()
    per_task = evaluate_tasks(policy, ident, cfg, plan, image_size, out)
    summary = {
        "version": RESULTS_VERSION,
        **ident,
        "simulator": cfg.simulator,
        "tasks": {
            t: {k: r[k] for k in ("success_rate", "stderr", "episodes", "per_camera", "seconds", "reused") if k in r}
            | ({"video": r["video"]} if "video" in r else {})
            for t, r in per_task.items()
        },
        **summarise(per_task),
        "cameras": plan.conditions,
        **plan.summary,
        "max_env_steps": cfg.max_env_steps,
        "frame_stride": cfg.frame_stride,
        "policy_steps": cfg.policy_steps,
        "control_hz": SIMULATORS[cfg.simulator] / cfg.frame_stride,
        "seconds": time.perf_counter() - t0,
    }
    atomic_write_text(out / "results.json", json.dumps(summary, indent=2))
    summary["out"] = str(out / "results.json")
    return summary
