#!/usr/bin/env python
"""One prepared GPU check of the paper-scale presets, written to one JSON file.

    bash scripts/device_check.sh --out device_check.json                 # <= 8 minutes on one H100
    bash scripts/device_check.sh --smoke --device cpu --out smoke.json   # every section at tiny size, CPU

Shape legend: b - batch, v - views, t - track frames, n - points, k - chunk steps, a - action dim,
f - video frames, l - codes.

Models: the ``paper`` presets (``--smoke``: the ``tiny`` ones) with seeded random weights, built
as the commands build them - tokenizer, forward and inverse by ``bench_policy.build_stages``
(configs derived from the tokenizer, text encoder and data with the commands' ``derive_field``,
saved as the trainer saves them) and loaded with ``from_pretrained``; the video model by
``video_diffusion.train.resolve_model_config`` on its preset's tokenizer.

Sections, in the order they run (the two cheap measurements first, so a slow training section
cannot starve them); each is timed and guarded - a failure is recorded as an error string and
the other sections still run - and the JSON is rewritten atomically when a section (or a stage
of section ``train_presets``) starts and ends, so a timeout leaves everything finished so far:

1. ``policy_latency``: the control step (``select_action`` at batch 1, the action copied to the
   host) of a policy bundle of those tokenizer, forward and inverse models (``save_bundle``,
   ``AmplifyPolicy.from_pretrained``); ms per step and Hz against 100 Hz.
2. ``kv_sampling``: one 15-code greedy plan at batch 32 of that forward model with the KV cache
   and with full recomputation (the reference), interleaved; both times, the speed-up, identical plans.
3. ``train_presets``: the model of each stage - tokenizer, forward, inverse
   (configs/{tokenizer,forward,inverse}/paper.yaml) and the AVDC-size video model
   (configs/video/avdc.yaml; the video branch has no ``paper`` preset) - trained by the project's
   ``Trainer`` (bf16 autocast where the GPU supports it, the preset's batch, accumulation,
   optimiser and clipping; warm-up shortened) on a small fixed set of learnable synthetic
   batches, for up to ``--max_steps`` optimizer steps or the stage's time budget (the trainer's
   ``time_limit_s``): samples/s, peak GPU memory, parameters, the loss at the start, the end and
   points between. A micro-batch that does not fit the GPU is halved, its accumulation doubled
   (the same total batch), and the stage records it under ``out_of_memory_at``.
4. ``tokenizer_auc``: the paper tokenizer at the paper's batch (64 x 4 = 256) for as many steps
   as fit in ``--tokenizer_budget_s`` on blob track windows (a disc of points moving coherently
   over a static background), then ``amplify_wm.metrics`` scores (``TrackScores``: all and
   ``moving_points``) on held-out windows against zero motion.

Nothing is downloaded: image encoders are built with ``vision_weights none`` (random init,
frozen where the preset freezes them, their tokens cached once as the stages do), text
embeddings are synthetic vectors of the presets' widths, and the policy gets
``bench_policy.StandInTextEncoder`` (it caches each instruction's embedding, so the control step
does not depend on it). The JSON says so under ``weights``.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import gc
import json
import logging
import math
import os
import resource
import sys
import tempfile
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(1, str(ROOT / "benchmarks"))  # bench_policy, bench_forward, param_counts: reused, not copied

log = logging.getLogger("device_check")

SECTION_ORDER = ("policy_latency", "kv_sampling", "train_presets", "tokenizer_auc")
STAGES = ("tokenizer", "forward", "inverse", "video")
TARGET_HZ = 100.0  # the control step should allow >= 100 Hz on a GPU (5x the paper's 20 Hz control rate)
# Each stage's preset: (the full check's, --smoke's). The video branch has no paper preset: AVDC's size.
PRESETS = {
    "tokenizer": ("configs/tokenizer/paper.yaml", "configs/tokenizer/tiny.yaml"),
    "forward": ("configs/forward/paper.yaml", "configs/forward/tiny.yaml"),
    "inverse": ("configs/inverse/paper.yaml", "configs/inverse/tiny.yaml"),
    "video": ("configs/video/avdc.yaml", "configs/video/tiny.yaml"),
    "video_tokenizer": ("configs/tokenizer/experiments.yaml", "configs/tokenizer/experiments.yaml"),
}
# --smoke's overrides of a tiny preset, through the commands' override path (the tiny video model's
# 32 x 32 x 5 frames take seconds a step on a CPU; 16 x 16 x 3 keeps the smoke run under a minute).
SMOKE_OVERRIDES = {"video": {"model.image_size": [16, 16], "model.future_frames": 2}}


# ---------------------------------------------------------------------- the JSON record
def _finite(x):
    """Non-finite floats become strings ("nan", "inf"): the file stays strict JSON and a test sees them."""
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    return x


class Check:
    """The run's record, its deadline, and the guarded sections."""

    def __init__(self, args, out: Path, torch, t0: float):
        self.args, self.out, self.torch = args, out, torch
        self.t0 = t0  # main() started (torch's import included in wall_s)
        self.deadline = self.t0 + args.budget_s
        self.device = torch.device(args.device)
        self.size = "tiny" if args.smoke else "paper"  # the tokenizer / forward / inverse presets' size
        self.tmp = tempfile.TemporaryDirectory(prefix="device_check_")  # removed when the check ends
        self._stage_dirs: dict[str, Path] | None = None
        cuda = self.device.type == "cuda"
        self.bf16 = cuda and torch.cuda.is_bf16_supported()
        self.record: dict = {
            "check": "amplify-wm device check (scripts/device_check.py)",
            "command": " ".join([Path(sys.executable).name, *sys.argv]),
            "mode": "smoke" if args.smoke else "full",
            "started": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "torch": torch.__version__,
            "cuda_runtime": torch.version.cuda,
            "device": {
                "type": self.device.type,
                "name": torch.cuda.get_device_name(self.device) if cuda else "cpu",
                "capability": list(torch.cuda.get_device_capability(self.device)) if cuda else None,
                "total_memory_gb": round(torch.cuda.get_device_properties(self.device).total_memory / 2**30, 1)
                if cuda
                else None,
                "cpu_threads": torch.get_num_threads(),
            },
            "training_dtype": "bf16 autocast" if self.bf16 else "fp32",
            "inference_dtype": "fp32 (as the policy runs)",
            "float32_matmul_precision": torch.get_float32_matmul_precision(),
            "budget_s": args.budget_s,
            "weights": {
                "vision_weights": "none: ResNet-18 random init, frozen where the preset freezes it "
                "(its tokens cached once, as the stages cache them); nothing downloaded",
                "text_encoder": "none: synthetic embeddings of the presets' widths (T5-small 512 for the "
                "forward model, MiniLM 384 tokens for the video model); the policy uses "
                "bench_policy.StandInTextEncoder",
            },
            "order": [s for s in SECTION_ORDER if s in args.sections],
            "sections": {},
            "finished": False,
        }

    def stage_dirs(self) -> dict[str, Path]:
        """Model dirs of the ``size`` presets with seeded random weights, built once and shared by the
        sections (each loads its own copy with ``from_pretrained``): tokenizer, forward and inverse by
        ``bench_policy.build_stages`` (configs derived from the tokenizer, text encoder and data as the
        commands derive them, saved as the trainer saves them); the video preset's tokenizer as
        ``train tokenizer`` builds and saves it."""
        if self._stage_dirs is None:
            import bench_policy as bp

            from amplify_wm.config import to_dict
            from amplify_wm.models.tokenizer import MotionTokenizer
            from amplify_wm.training.trainer import seed_everything

            root = Path(self.tmp.name) / "stages"
            dirs, _ = bp.build_stages(self.size, root, use_codes=True)
            cfg = preset(self, "video_tokenizer")
            seed_everything(cfg.train.seed)
            dirs["video_tokenizer"] = MotionTokenizer(cfg.model).save_pretrained(
                root / "video_tokenizer", extra={"data": to_dict(cfg.data)}
            )
            self._stage_dirs = dirs
        return self._stage_dirs

    def write(self) -> None:
        from amplify_wm.config import atomic_write_text

        self.record["wall_s"] = round(time.perf_counter() - self.t0, 2)
        atomic_write_text(self.out, json.dumps(_finite(self.record), indent=2, allow_nan=False) + "\n")

    def left(self) -> float:
        return self.deadline - time.perf_counter()

    def budget(self, want: float, reserve: float) -> float:
        """``want`` seconds, or what the deadline leaves after ``reserve`` seconds for what follows (>= 2)."""
        return max(2.0, min(want, self.left() - reserve))

    def guarded(self, record: dict, fn, *args) -> dict:
        """``record`` filled by ``fn(*args)`` (a dict), timed; an exception is recorded, not raised."""
        t0 = time.perf_counter()
        record.update(status="running")
        self.write()
        try:
            record.update(fn(*args))
            record["status"] = "ok"
        except Exception as err:  # noqa: BLE001 - one failure must not stop the other sections
            record.update(
                status="error", error=f"{type(err).__name__}: {err}", traceback=traceback.format_exc(limit=8)[-4000:]
            )
            log.error("%s failed: %s", record.get("name", "?"), err)
        finally:
            record["seconds"] = round(time.perf_counter() - t0, 2)
            free_memory(self)
            self.write()
        return record

    def run(self, name: str) -> None:
        rec = self.record["sections"].setdefault(name, {"name": name})
        log.info("section %s (%.0f s left)", name, self.left())
        self.guarded(rec, SECTIONS[name], self)


# ---------------------------------------------------------------------- device helpers
def sync(check: Check) -> None:
    if check.device.type == "cuda":
        check.torch.cuda.synchronize(check.device)


def free_memory(check: Check) -> None:
    gc.collect()
    if check.device.type == "cuda":
        check.torch.cuda.empty_cache()


def reset_peak(check: Check) -> None:
    free_memory(check)
    if check.device.type == "cuda":
        check.torch.cuda.reset_peak_memory_stats(check.device)


def peak_memory(check: Check) -> dict:
    mb = 2**20
    if check.device.type == "cuda":
        t = check.torch.cuda
        return {
            "peak_gpu_allocated_mb": round(t.max_memory_allocated(check.device) / mb, 1),
            "peak_gpu_reserved_mb": round(t.max_memory_reserved(check.device) / mb, 1),
        }
    # No per-section peak on the CPU: the process's peak resident memory so far.
    return {"peak_rss_mb_process_so_far": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)}


def parameter_count(model) -> dict:
    from param_counts import counts  # {total, frozen, trainable}, as benchmarks/param_counts.py counts them

    return counts(model)


# ---------------------------------------------------------------------- section 1: policy latency
def policy_latency(check: Check) -> dict:
    """Control steps of a paper-preset AMPLIFY bundle at batch 1 (``--smoke``: the tiny presets)."""
    import bench_policy as bp
    import numpy as np

    args = check.args
    steps, warmup = (5, 2) if args.smoke else (args.policy_steps, 5)
    reset_peak(check)
    # 1. Stages with seeded random weights, bundled and loaded as bench_policy does.
    policy, text_name, build_s = latency_policy(check)
    # 2. Control steps; the action goes to the host, as an environment needs it.
    times, action = control_steps(check, policy, bp.observations(policy, warmup + steps))
    # 3. The summary.
    run = times[warmup:]
    ms = 1000 * bp.median(run)
    hz = 1000 / ms
    return {
        "presets": [f"configs/{s}/{check.size}.yaml" for s in ("tokenizer", "forward", "inverse")],
        "weights": "seeded random (bench_policy.build_stages), vision_weights none",
        "text_encoder": f"stand-in for {text_name} (cached per instruction: not in the control step)",
        "cameras": policy.cameras,
        "image_size": list(policy.image_size),
        "batch": 1,
        "execution": "temporal ensembling, a new KV-cached greedy plan and chunk every step",
        "parameters": {
            "tokenizer": parameter_count(policy.tokenizer)["total"],
            "forward": parameter_count(policy.forward)["total"],
            "inverse": parameter_count(policy.inverse)["total"],
        },
        "build_save_load_s": round(build_s, 2),
        "warmup_steps": warmup,
        "steps_timed": steps,
        "first_step_ms": round(1000 * times[0], 2),
        "step_ms": {
            "median": round(ms, 3),
            "p90": round(1000 * bp.p90(run), 3),
            "min": round(1000 * min(run), 3),
            "max": round(1000 * max(run), 3),
        },
        "hz_median": round(hz, 1),
        "hz_p90_step": round(1 / bp.p90(run), 1),
        "target_hz": TARGET_HZ,
        "meets_target_median": bool(hz >= TARGET_HZ),
        "paper_hz": bp.PAPER_HZ,
        "actions_finite": bool(np.isfinite(action.numpy()).all()),
        **peak_memory(check),
    }


def latency_policy(check: Check):
    """(policy, its text encoder's name, seconds to bundle and load it) on ``check.device``: the
    check's stages bundled, with a stand-in text encoder (no text weights needed)."""
    import bench_policy as bp

    from policy.bundle import save_bundle
    from policy.runtime import AmplifyPolicy

    with tempfile.TemporaryDirectory(prefix="device_check_policy_") as tmp:
        t0 = time.perf_counter()
        dirs = check.stage_dirs()
        bundle = save_bundle(Path(tmp) / "bundle", dirs["tokenizer"], dirs["forward"], dirs["inverse"])
        text_name = json.loads((bundle / "bundle.json").read_text())["text"]["name"]
        text = bp.StandInTextEncoder(bp.TEXT_DIMS[text_name])
        policy = AmplifyPolicy.from_pretrained(bundle, device=check.device, text_encoder=text)
        return policy, text_name, time.perf_counter() - t0


def control_steps(check: Check, policy, obs: list[dict]):
    """Seconds of each ``select_action`` (the action copied to the host), and the last action."""
    torch = check.torch
    times = []
    with torch.no_grad():
        for o in obs:
            sync(check)
            t0 = time.perf_counter()
            action = policy.select_action(o).cpu()
            times.append(time.perf_counter() - t0)
    if tuple(action.shape) != (1, policy.action_dim) or not torch.isfinite(action).all():
        raise RuntimeError(f"select_action gave {tuple(action.shape)} (finite: {bool(torch.isfinite(action).all())})")
    return times, action


# ---------------------------------------------------------------------- section 2: KV-cached sampling
def kv_sampling(check: Check) -> dict:
    """Greedy plans with and without the KV cache, interleaved, at batch 32 (``--smoke``: tiny, batch 2)."""
    import bench_forward as bf

    from amplify_wm.data import keys
    from amplify_wm.models.forward import IMAGE_FEATURES, ForwardModel

    torch, args = check.torch, check.args
    b, repeats = (2, 1) if args.smoke else (args.sampling_batch, args.sampling_repeats)
    reset_peak(check)
    model = ForwardModel.from_pretrained(check.stage_dirs()["forward"]).eval().to(check.device)
    batch = {k: v.to(check.device) for k, v in bf.inputs(model, b).items()}
    with torch.no_grad():
        batch[IMAGE_FEATURES] = model.cond.image_tokens(batch.pop(keys.IMAGES))  # the loop alone: tokens given
    times: dict[bool, list[float]] = {True: [], False: []}
    plans = {}
    for _ in range(repeats + 1):  # the first round warms up (kernels, allocator)
        for use_cache in (True, False):
            sync(check)
            t0 = time.perf_counter()
            plans[use_cache] = model.generate(batch, use_cache=use_cache)
            sync(check)
            times[use_cache].append(time.perf_counter() - t0)
    kv, full = bf.median(times[True][1:]), bf.median(times[False][1:])
    c = model.config
    prefix = model.cond.length + 1
    return {
        "preset": preset_file(check, "forward"),
        "batch": b,
        "repeats": repeats,
        "codes": c.code_length,
        "weights": "seeded random (bench_policy.build_stages), vision_weights none; image tokens given",
        "decoder_parameters": bf.decoder_parameters(model),
        "plan_ms_kv_cache": round(1000 * kv, 3),
        "plan_ms_full_recompute": round(1000 * full, 3),
        "speedup_kv_over_full": round(full / kv, 2),
        "position_count_ratio": round(sum(prefix + i for i in range(c.code_length)) / (prefix + c.code_length - 1), 2),
        "codes_per_s_kv_cache": round(b * c.code_length / kv, 1),
        "same_plans": bool(torch.equal(plans[True], plans[False])),
        **peak_memory(check),
    }


# ---------------------------------------------------------------------- synthetic data
def dict_dataset(tensors: dict):
    """Samples ``{key: tensor[i]}`` of equally long tensors held in memory (torch's ``StackDataset``)."""
    from torch.utils.data import StackDataset

    return StackDataset(**tensors)


def blob_tracks(
    torch,
    n: int,
    views: int,
    horizon: int = 16,
    grid: int = 20,
    image_size=(128, 128),
    max_speed_px: float = 3.0,
    seed: int = 0,
):
    """(n v t p 2) normalised (row, col) tracks of the 20 x 20 grid: in each view the points inside one
    disc (centre in [-0.6, 0.6], radius 0.25-0.5: ~12 % of the points, as much as moves in Meta-World)
    move together with a constant velocity (up to ``max_speed_px`` pixels per step per axis) plus a
    constant acceleration (up to 0.1 px/step^2); the rest is static background. Clamped to the image."""
    from amplify_wm.tracks.grid import grid_points

    g = torch.Generator().manual_seed(seed)
    start = torch.from_numpy(grid_points(grid))  # (p 2)
    centre = torch.rand(n, views, 1, 2, generator=g) * 1.2 - 0.6  # (n v 1 2)
    radius = 0.25 + 0.25 * torch.rand(n, views, 1, generator=g)  # (n v 1)
    inside = ((start - centre).norm(dim=-1) < radius).float()  # (n v p)
    vel = (torch.rand(n, views, 1, 2, generator=g) * 2 - 1) * max_speed_px  # (n v 1 2) px per step
    acc = (torch.rand(n, views, 1, 2, generator=g) * 2 - 1) * 0.1  # (n v 1 2) px per step^2
    k = torch.arange(horizon - 1, dtype=torch.float32)[:, None]  # (s 1)
    px = vel + acc * k  # (n v s 2) displacement per step
    disp = torch.cat([torch.zeros(n, views, 1, 2), px.cumsum(2)], dim=2)  # (n v t 2) px from frame 0
    disp = disp / (torch.tensor(image_size, dtype=torch.float32) / 2)  # normalised units per axis
    tracks = start + inside[:, :, None, :, None] * disp[:, :, :, None, :]  # (n v t p 2)
    return tracks.clamp(-1, 1).contiguous()


def _tasks(torch, n: int, k: int, seed: int):
    """(n) task id of every sample and a generator: k 'tasks', each with fixed targets (learnable)."""
    g = torch.Generator().manual_seed(seed)
    return torch.arange(n) % k, g


def _images(torch, task, views: int, size, g):
    """(n v H W 3) uint8: per task and view a smooth random pattern, per sample a little noise."""
    k = int(task.max()) + 1
    base = torch.rand(k, views, 3, 8, 8, generator=g)
    base = torch.nn.functional.interpolate(
        base.flatten(0, 1), size=tuple(size), mode="bilinear", align_corners=False
    ).view(k, views, 3, *size)
    noisy = base[task] + 0.05 * torch.randn(len(task), views, 3, *size, generator=g)
    return (noisy.clamp(0, 1) * 255).round().to(torch.uint8).permute(0, 1, 3, 4, 2).contiguous()


@dataclasses.dataclass
class Stage:
    model: object
    data: object  # a map-style dataset of {key: tensor} samples (dict_dataset)
    train: object  # TrainConfig of the preset
    data_note: str


def frames(check: Check, frozen: bool, encode, images, key_images: str, chunk: int = 64) -> dict:
    """The frames as the stages feed them: a frozen encoder's tokens of all frames, computed once and
    stored as float16 (what the stages' caches hold), or the frames themselves for an encoder that learns."""
    from amplify_wm.models.forward import IMAGE_FEATURES

    torch = check.torch
    if not frozen:
        return {key_images: images}
    out = []
    with torch.no_grad():
        for i in range(0, len(images), chunk):
            out.append(encode(images[i : i + chunk].to(check.device)).to(torch.float16).cpu())
    return {IMAGE_FEATURES: torch.cat(out)}


def preset(check: Check, name: str):
    """The stage's preset, loaded as its command loads it (the tokenizer with its camera names)."""
    from amplify_wm.commands.forward import TrainForwardConfig
    from amplify_wm.commands.tokenizer import TrainTokenizerConfig, with_view_names
    from amplify_wm.config import load_config
    from policy.train import TrainInverseConfig
    from video_diffusion.train import TrainVideoConfig

    classes = {
        "tokenizer": TrainTokenizerConfig,
        "forward": TrainForwardConfig,
        "inverse": TrainInverseConfig,
        "video": TrainVideoConfig,
        "video_tokenizer": TrainTokenizerConfig,
    }
    cfg = load_config(
        classes[name], ROOT / preset_file(check, name), SMOKE_OVERRIDES.get(name) if check.args.smoke else None
    )
    return with_view_names(cfg) if classes[name] is TrainTokenizerConfig else cfg


def build_tokenizer(check: Check, n: int) -> Stage:
    from amplify_wm.data import keys
    from amplify_wm.models.tokenizer import MotionTokenizer

    model = MotionTokenizer.from_pretrained(check.stage_dirs()["tokenizer"])
    m = model.config
    tracks = blob_tracks(check.torch, n, m.num_views, m.horizon, int(round(m.num_points**0.5)), m.image_size, seed=1)
    return Stage(
        model,
        dict_dataset({keys.TRACKS: tracks}),
        preset(check, "tokenizer").train,
        f"{n} fixed blob-track windows (a disc of points moving coherently over a static background, "
        f"{m.num_views} views x {m.horizon} steps x {m.num_points} points), reshuffled every epoch",
    )


def build_forward(check: Check, n: int, k_tasks: int = 16) -> Stage:
    from amplify_wm.data import keys
    from amplify_wm.models.forward import CODES, TEXT_EMB, ForwardModel

    torch = check.torch
    model = ForwardModel.from_pretrained(check.stage_dirs()["forward"]).to(check.device)
    m = model.config
    task, g = _tasks(torch, n, k_tasks, seed=2)
    images = _images(torch, task, m.cond.num_views, m.cond.image_size, g)
    data = {
        **frames(check, m.cond.vision_frozen, model.cond.image_tokens, images, keys.IMAGES),
        TEXT_EMB: torch.randn(k_tasks, m.cond.text_dim, generator=g)[task]
        + 0.05 * torch.randn(n, m.cond.text_dim, generator=g),
        CODES: torch.randint(0, m.codebook_size, (k_tasks, m.code_length), generator=g)[task],
    }
    return Stage(
        model,
        dict_dataset(data),
        preset(check, "forward").train,
        f"{n} samples of {k_tasks} tasks: per task fixed frames (+ noise; a frozen encoder's tokens cached), "
        "a text embedding (+ noise) and a fixed code sequence to predict",
    )


def build_inverse(check: Check, n: int, k_tasks: int = 16) -> Stage:
    from amplify_wm.data import keys
    from amplify_wm.models.forward import CODES
    from policy.inverse import InverseDynamics

    torch = check.torch
    model = InverseDynamics.from_pretrained(check.stage_dirs()["inverse"]).to(check.device)
    m = model.config
    d, a, k = m.proprio_dim, m.action_dim, m.chunk_size
    task, g = _tasks(torch, n, k_tasks, seed=3)
    images = _images(torch, task, m.vision.num_views, m.vision.image_size, g)
    proprio = torch.randn(n, d, generator=g)
    # Actions (the bundle's normalisation takes them in [-1, 1]): a smooth per-task chunk plus a term
    # that depends on the proprio (both must be read).
    phase = torch.rand(k_tasks, 1, a, generator=g) * 2 * math.pi
    freq = 0.5 + torch.rand(k_tasks, 1, a, generator=g)
    steps = torch.arange(k, dtype=torch.float32)[None, :, None] / k  # (1 k 1)
    chunk = 0.6 * torch.sin(2 * math.pi * freq * steps + phase)  # (tasks k a)
    mix = torch.randn(d, a, generator=g) / math.sqrt(d)
    actions = (chunk[task] + 0.3 * torch.tanh(proprio @ mix)[:, None]).clamp(-0.95, 0.95)  # (n k a)
    mask = torch.ones(n, k, dtype=torch.bool)
    mask[::8, k // 2 :] = False  # every 8th window ends mid-chunk (an episode's end)
    data = {
        **frames(check, m.vision.vision_frozen, model.image_tokens, images, keys.IMAGES),
        keys.PROPRIO: proprio,
        keys.ACTIONS: actions,
        keys.ACTION_MASK: mask,
    }
    if m.use_codes:
        data[CODES] = torch.randint(0, m.codebook_size, (k_tasks, m.code_length), generator=g)[task]
    return Stage(
        model,
        dict_dataset(data),
        preset(check, "inverse").train,
        f"{n} windows of {k_tasks} tasks: fixed frames (+ noise; a frozen encoder's tokens cached) and codes "
        f"per task, random proprio ({d}-d); actions ({k} x {a}) = a smooth per-task chunk + "
        "tanh(proprio @ W); every 8th chunk masked after its middle",
    )


def build_video(check: Check, n: int, k_tasks: int = 8) -> Stage:
    from bench_policy import TEXT_DIMS

    from amplify_wm.models.encoders import resolve_text_config  # text.name auto: T5 where its weights are, else MiniLM
    from amplify_wm.models.forward import CODES
    from amplify_wm.models.tokenizer import load_tokenizer
    from amplify_wm.training.trainer import seed_everything
    from video_diffusion.model import TEXT_MASK, TEXT_TOKENS, VIDEO, VideoDiffusion, frame_steps
    from video_diffusion.train import resolve_model_config

    torch = check.torch
    # As build_video_model (train video's steps 1-2), with the text encoder's width instead of its cache
    # (no text weights here) and the preset's tokenizer, with random weights, from check.stage_dirs().
    cfg = preset(check, "video")
    cfg = dataclasses.replace(
        cfg, text=resolve_text_config(cfg.text), tokenizer=str(check.stage_dirs()["video_tokenizer"])
    )
    tokenizer = load_tokenizer(cfg.tokenizer)
    m = resolve_model_config(cfg, TEXT_DIMS[cfg.text.name], tokenizer)
    seed_everything(cfg.train.seed)
    model = VideoDiffusion(m)
    model.set_code_table(tokenizer[0].code_table())
    task, g = _tasks(torch, n, k_tasks, seed=4)
    # Clips: a coloured square moving with its task's velocity over a fixed gradient background.
    h, w = m.image_size
    f = m.future_frames + 1
    t = torch.from_numpy(frame_steps(m.horizon, m.future_frames)).float()  # (f) track step of each frame
    rows, cols = torch.meshgrid(torch.linspace(-1, 1, h), torch.linspace(-1, 1, w), indexing="ij")
    background = torch.stack([0.3 * rows, 0.3 * cols, 0.2 * (rows + cols)])  # (3 h w) in [-1, 1]
    vel = (torch.rand(k_tasks, 2, generator=g) * 2 - 1) * 0.06  # normalised units per track step
    colour = torch.rand(k_tasks, 3, 1, 1, generator=g) * 1.6 - 0.8
    start = torch.rand(n, 2, generator=g) * 1.0 - 0.5
    centre = start[:, None] + vel[task][:, None] * t[None, :, None]  # (n f 2)
    half = 0.2
    inside = ((rows - centre[..., 0, None, None]).abs() < half) & ((cols - centre[..., 1, None, None]).abs() < half)
    video = torch.where(inside[:, :, None], colour[task][:, None], background[None, None])  # (n f 3 h w)
    tokens = 8
    text = torch.randn(k_tasks, tokens, m.text_dim, generator=g)[task]
    data = {
        VIDEO: video.clamp(-1, 1).contiguous(),
        TEXT_TOKENS: text,
        TEXT_MASK: torch.ones(n, tokens, dtype=torch.bool),
        CODES: torch.randint(0, m.codebook_size, (k_tasks, m.code_length), generator=g)[task],
    }
    assert data[VIDEO].shape[1] == f
    return Stage(
        model,
        dict_dataset(data),
        cfg.train,
        f"{n} clips (1 + {m.future_frames} frames, {h} x {w}) of {k_tasks} tasks: a coloured square moving "
        f"with its task's velocity over a fixed gradient; per task {tokens} text tokens and a code sequence",
    )


BUILDERS = {"tokenizer": build_tokenizer, "forward": build_forward, "inverse": build_inverse, "video": build_video}


# ---------------------------------------------------------------------- training through the project's Trainer
def train_config(check: Check, train, max_steps: int, budget_s: float, micro: tuple[int, int] | None = None):
    """The preset's optimisation with the check's bookkeeping: in-memory data, no trackers, short warm-up,
    at most ``max_steps`` steps or ``budget_s`` seconds of training (``time_limit_s``: the step that
    reaches it is the last); ``micro`` = (batch_size, grad_accum) instead of the preset's (smoke: (2, 2))."""
    over = dict(
        steps=max_steps,
        time_limit_s=budget_s,
        warmup_steps=min(train.warmup_steps, check.args.warmup_steps),
        log_every=1,
        eval_every=0,
        save_every=0,
        tracker="none",
        progress=False,
        num_workers=0,
        resume=False,
        mixed_precision="bf16" if check.bf16 else "no",
    )
    if check.args.smoke:
        micro = (2, 2)
    if micro is not None:
        over.update(batch_size=micro[0], grad_accum=micro[1])
    return dataclasses.replace(train, **over)


def summarize_log(log_file: Path, total_batch: int) -> dict:
    """Loss at the start, the end and between; samples/s after the first steps (allocator, kernels)."""
    rows = [r for r in map(json.loads, log_file.read_text().splitlines()) if r.get("split") == "train"]
    if not rows:
        raise RuntimeError(f"{log_file} holds no training step")
    n = len(rows)
    losses = [float(r["loss"]) for r in rows]
    k = max(1, n // 10)
    picks = sorted({round(i * (n - 1) / 9) for i in range(10)})
    skip = min(3, n - 2) if n > 2 else 0  # the first steps pay for allocation and kernel selection
    span = rows[-1]["time_s"] - (rows[skip - 1]["time_s"] if skip else 0.0)

    def extra(r: dict) -> dict:  # the model's own metrics (and grad_norm where the preset clips)
        return {key: v for key, v in r.items() if key not in ("split", "step", "lr", "time_s", "cpu_s", "loss")}

    return {
        "steps": rows[-1]["step"],
        "samples_per_s": round(total_batch * (n - skip) / span, 2) if span > 0 else None,
        "step_s": round(span / (n - skip), 4) if span > 0 else None,
        "train_time_s": round(rows[-1]["time_s"], 2),
        "loss_start": losses[0],
        "loss_end": losses[-1],
        "loss_start_mean_first_10pct": sum(losses[:k]) / k,
        "loss_end_mean_last_10pct": sum(losses[-k:]) / k,
        "loss_fell": bool(sum(losses[-k:]) / k < sum(losses[:k]) / k),
        "loss_curve": [[rows[i]["step"], losses[i]] for i in picks],
        "metrics_start": extra(rows[0]),
        "metrics_end": extra(rows[-1]),
    }


def fit_budgeted(
    check: Check, stage: Stage, max_steps: int, budget_s: float, out_dir: Path, micro: tuple[int, int] | None = None
) -> dict:
    """Train ``stage`` with the project's Trainer for up to ``max_steps`` steps or ``budget_s`` seconds."""
    from amplify_wm.training.trainer import Trainer

    cfg = train_config(check, stage.train, max_steps, budget_s, micro)
    trainer = Trainer(stage.model, stage.data, None, cfg, out_dir, run_config={"check": "device_check"})
    t0 = time.perf_counter()
    trainer.fit()
    sync(check)
    fit_s = time.perf_counter() - t0
    world = json.loads((out_dir / "world.json").read_text())
    return {
        "preset_train": {
            "batch_size": stage.train.batch_size,
            "grad_accum": stage.train.grad_accum,
            "lr": stage.train.lr,
            "betas": list(stage.train.betas),
            "weight_decay": stage.train.weight_decay,
            "clip_grad": stage.train.clip_grad,
            "ema": stage.train.ema,
            "warmup_steps": stage.train.warmup_steps,
        },
        "ran_with": {
            "batch_size": cfg.batch_size,
            "grad_accum": cfg.grad_accum,
            "total_batch": world["total_batch"],
            "warmup_steps": cfg.warmup_steps,
            "max_steps": max_steps,
            "budget_s": round(budget_s, 1),
            "mixed_precision": world["mixed_precision"],
        },
        "fit_s": round(fit_s, 2),
        **summarize_log(out_dir / "train_log.jsonl", world["total_batch"]),
    }


def train_stage(check: Check, name: str, budget_s: float, reserve_s: float) -> dict:
    """One stage of ``train_presets``: build its model and data, train, summarise. Out of GPU memory, the
    stage starts again with half the micro-batch and twice the accumulation (the same total batch)."""
    args, torch = check.args, check.torch
    micro, ooms = None, []
    while True:
        reset_peak(check)
        t0 = time.perf_counter()
        # A small fixed set (two optimizer steps of the preset's batch; video: four): learnable by memorising too.
        stage = BUILDERS[name](check, 8 if args.smoke else args.samples_per_stage[name])
        build_s = time.perf_counter() - t0
        params = parameter_count(stage.model)
        try:
            with tempfile.TemporaryDirectory(prefix=f"device_check_{name}_") as tmp:
                out = fit_budgeted(check, stage, args.max_steps, check.budget(budget_s, reserve_s), Path(tmp), micro)
            break
        except torch.cuda.OutOfMemoryError as err:
            batch, accum = micro or (stage.train.batch_size, stage.train.grad_accum)
            if batch == 1:
                raise
            ooms.append({"batch_size": batch, "grad_accum": accum, "error": str(err).splitlines()[0][:300]})
            log.warning(
                "%s: out of GPU memory at micro-batch %d; again with %d x %d", name, batch, batch // 2, accum * 2
            )
            micro = (batch // 2, accum * 2)
        del stage  # the failed attempt's model, optimizer and activations go before the next one is built
    result = {
        "data": stage.data_note,
        "samples": len(stage.data),
        "parameters": params,
        "build_and_data_s": round(build_s, 2),
        **out,
        **peak_memory(check),
    }
    if ooms:
        result["out_of_memory_at"] = ooms  # the preset's micro-batch did not fit this GPU
    return result


def train_presets(check: Check) -> dict:
    """Every stage's paper-size model for a few hundred steps (or its budget) on learnable synthetic batches."""
    args = check.args
    rec = check.record["sections"]["train_presets"]
    stages = rec.setdefault("stages", {})
    budgets = dict(zip(STAGES, args.stage_budget_s))
    reserve_after = {
        s: sum(budgets[t] for t in STAGES[i + 1 :]) + 10 * (len(STAGES) - i - 1) for i, s in enumerate(STAGES)
    }
    if "tokenizer_auc" in args.sections:
        reserve = args.tokenizer_budget_s + 30  # section 4 runs after: training + data + scoring
        reserve_after = {s: r + reserve for s, r in reserve_after.items()}
    for name in STAGES:
        if name not in args.stages:
            continue
        srec = stages.setdefault(name, {"name": f"train_presets.{name}", "preset": preset_file(check, name)})
        check.guarded(srec, train_stage, check, name, budgets[name], reserve_after[name])
    failed = [n for n, s in stages.items() if s.get("status") != "ok"]
    if failed:
        raise RuntimeError(f"stage(s) failed: {failed} (their 'error' fields say why)")
    return {"max_steps": args.max_steps, "stage_budget_s": budgets}


def preset_file(check: Check, name: str) -> str:
    return PRESETS[name][check.args.smoke]


# ---------------------------------------------------------------------- section 4: tokenizer Δ_AUC
def tokenizer_auc(check: Check) -> dict:
    """The paper tokenizer at batch 256 for the time budget on blob windows; held-out scores vs zero motion."""
    from amplify_wm.metrics import TrackScores

    torch, args = check.torch, check.args
    reset_peak(check)
    t0 = time.perf_counter()
    pool, held_out = (16, 8) if args.smoke else (args.tokenizer_windows, args.tokenizer_eval_windows)
    stage = build_tokenizer(check, pool)
    m = stage.model.config
    eval_tracks = blob_tracks(
        torch, held_out, m.num_views, m.horizon, int(round(m.num_points**0.5)), m.image_size, seed=12345
    )
    data_s = time.perf_counter() - t0
    budget = check.budget(args.tokenizer_budget_s, reserve=20)
    with tempfile.TemporaryDirectory(prefix="device_check_tokenizer_auc_") as tmp:
        train = fit_budgeted(check, stage, 5 if args.smoke else 1_000_000, budget, Path(tmp))
    # Held-out windows (another seed): reconstruction through the codes vs zero motion.
    model = stage.model.eval()
    scores = TrackScores(m.image_size)
    used = torch.zeros(model.codebook_size, dtype=torch.long)
    t1 = time.perf_counter()
    with torch.no_grad(), torch.autocast(check.device.type, dtype=torch.bfloat16, enabled=check.bf16):
        for i in range(0, held_out, 64):
            true = eval_tracks[i : i + 64].to(check.device)  # (b v t n 2)
            pred, idx = model.reconstruct_with_indices(true)
            zero = true[:, :, :1].expand_as(true)
            scores.add(true, {"tokenizer": pred.float(), "zero_motion": zero}, ["blob"] * len(true))
            used += torch.bincount(idx.flatten().cpu(), minlength=model.codebook_size)
    res = scores.result()
    p = used.double() / used.sum()
    perplexity = float(torch.exp(-(p[p > 0] * p[p > 0].log()).sum()))
    moving = res["moving_points"]
    return {
        "preset": preset_file(check, "tokenizer"),
        "train_data": stage.data_note,
        "held_out": f"{held_out} blob-track windows of another seed (12345)",
        "parameters": parameter_count(model),
        "data_s": round(data_s, 2),
        "train": train,
        "eval_s": round(time.perf_counter() - t1, 2),
        "all_points": {"tokenizer": res["tokenizer"], "zero_motion": res["zero_motion"]},
        "moving_points": {
            "share": moving["share"],
            "tokenizer": moving["tokenizer"],
            "zero_motion": moving["zero_motion"],
        },
        "moving_delta_auc_gain": moving["tokenizer"]["delta_auc"] - moving["zero_motion"]["delta_auc"],
        "codes_used": int((used > 0).sum()),
        "codebook_size": model.codebook_size,
        "code_perplexity": perplexity,
        "metric_note": "amplify_wm.metrics.TrackScores (track_metrics per coordinate incl. t = 0; moving_points "
        "= true track leaves its start by > 1 px)",
        **peak_memory(check),
    }


SECTIONS = {
    "policy_latency": policy_latency,
    "kv_sampling": kv_sampling,
    "train_presets": train_presets,
    "tokenizer_auc": tokenizer_auc,
}


# ---------------------------------------------------------------------- main
def parse_args(argv: list[str] | None):
    p = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__.split("\n\n", 2)[2],
    )
    p.add_argument("--out", default="device_check.json", help="the JSON file (default: device_check.json)")
    p.add_argument("--device", choices=("auto", "cuda", "cpu"), default="auto", help="auto: cuda when present")
    p.add_argument("--smoke", action="store_true", help="every section at tiny size (CPU: well under a minute)")
    p.add_argument("--sections", nargs="+", choices=SECTION_ORDER, default=list(SECTION_ORDER))
    p.add_argument("--stages", nargs="+", choices=STAGES, default=list(STAGES), help="of section train_presets")
    p.add_argument(
        "--budget_s",
        type=float,
        default=None,
        help="the whole run's deadline; later training budgets shrink to meet it (default 450; smoke 120)",
    )
    p.add_argument(
        "--stage_budget_s",
        type=float,
        nargs=4,
        default=None,
        metavar=("TOK", "FWD", "INV", "VIDEO"),
        help="training seconds per stage in train_presets (default 25 30 25 45; smoke 10 each)",
    )
    p.add_argument(
        "--max_steps", type=int, default=None, help="optimizer steps per stage at most (default 300; smoke 3)"
    )
    p.add_argument(
        "--warmup_steps", type=int, default=10, help="learning-rate warm-up, shortened from the presets' 1000"
    )
    p.add_argument(
        "--tokenizer_budget_s", type=float, default=None, help="training seconds of tokenizer_auc (default 150)"
    )
    p.add_argument("--tokenizer_windows", type=int, default=16384, help="training windows of tokenizer_auc")
    p.add_argument("--tokenizer_eval_windows", type=int, default=1024, help="held-out windows of tokenizer_auc")
    p.add_argument("--policy_steps", type=int, default=50, help="timed control steps")
    p.add_argument("--sampling_batch", type=int, default=32)
    p.add_argument("--sampling_repeats", type=int, default=3)
    args = p.parse_args(argv)
    smoke = args.smoke
    if args.budget_s is None:
        args.budget_s = 120.0 if smoke else 450.0
    if args.stage_budget_s is None:
        args.stage_budget_s = [10.0] * 4 if smoke else [25.0, 30.0, 25.0, 45.0]  # smoke: 3 steps on a busy CPU
    if args.max_steps is None:
        args.max_steps = 3 if smoke else 300
    if args.tokenizer_budget_s is None:
        args.tokenizer_budget_s = 3.0 if smoke else 150.0
    if args.max_steps < 1:
        p.error(f"--max_steps must be >= 1, got {args.max_steps}")
    # Fixed synthetic samples per stage: two optimizer steps of the paper batch (256); video four of 16 clips.
    args.samples_per_stage = {"tokenizer": 512, "forward": 512, "inverse": 512, "video": 64}
    return args


def main(argv: list[str] | None = None) -> int:
    t0 = time.perf_counter()
    args = parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s", datefmt="%H:%M:%S")
    for name in ("accelerate", "amplify_wm", "policy", "video_diffusion"):
        logging.getLogger(name).setLevel(logging.WARNING)
    os.environ.setdefault("HF_HUB_OFFLINE", "1")  # nothing is fetched, whatever a library would try
    os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
    if args.device == "cpu":
        os.environ["CUDA_VISIBLE_DEVICES"] = ""  # the Trainer picks the GPU whenever one is visible
    import torch

    if args.device == "auto":
        args.device = "cuda" if torch.cuda.is_available() else "cpu"
    if args.device == "cuda" and not torch.cuda.is_available():
        raise SystemExit("device_check: --device cuda, but torch sees no GPU (torch.cuda.is_available() is False)")
    out = Path(args.out).resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    check = Check(args, out, torch, t0)
    check.write()
    for name in SECTION_ORDER:
        if name in args.sections:
            check.run(name)
    check.record["finished"] = True
    check.record["errors"] = [n for n, s in check.record["sections"].items() if s.get("status") != "ok"]
    check.write()
    log.info("wrote %s (%.0f s; errors: %s)", out, check.record["wall_s"], check.record["errors"] or "none")
    return 1 if check.record["errors"] else 0


if __name__ == "__main__":
    sys.exit(main())
