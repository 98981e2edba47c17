"""Where the zero-shot chain breaks: the inverse model's action error under true codes, plans, none.

    OMP_NUM_THREADS=1 .venv/bin/python scripts/experiments/zero_shot_diagnosis.py \
        --experiment configs/experiments/zero_shot_cpu.yaml \
        --inverse runs/experiments/stages/inverse/ac246de20654985e \
        --bc runs/experiments/stages/inverse/7024f1c72761fe7e \
        --out runs/experiments/zero_shot_cpu/diagnosis.json

Shape legend: b - batch, v - views, h - track steps, n - points, l - codes, k - chunk steps,
a - action dim, p - image tokens, c - token width.

Offline, on demonstration windows (frame, proprio, the expert's next ``chunk_size`` actions),
through the inverse stage's own input pipeline (``make_inverse_inputs``) and caches
(``amplify_wm.data.inputs.true_codes``, ``forward_plans``):

1. groups: the held-out tasks of the experiment, every episode (split ``all``: the inverse
   models saw none of them), from the experiment's data; the training tasks' validation episodes
   (split ``val``) of the inverse models' data; and, where that is other data (play), of the
   experiment's too (``training_demos``; ``diagnosis_groups``);
2. per window, the motion codes under each condition:
   ``true_codes`` - the frozen tokenizer's codes of the true tracks (a perfect forward model),
   ``plans``      - the frozen forward model's greedy plan from the frame and instruction (what
                    the closed-loop policy reads),
   ``zero_motion``- the tokenizer's codes of zero motion (every point stays at its first-frame
                    position): codes that say "nothing moves";
3. the AMPLIFY inverse model's chunk (Gaussian mean) under each condition, and BC's (no codes);
4. action MSE over the valid chunk steps (the model's ``pad_mode mask``: steps past the episode's
   end are dropped; no discount), pooled per step and action dimension, in the model's
   normalised action space ([-1, 1], targets clamped, as the training loss sees them) and in raw
   units; ``zero_action`` (predicting 0) is the scale reference;
5. the forward model's token accuracy (plan == true code, per position) on every window; for the
   held-out tasks also split by whether the forward model trained on the episode's video
   (its own ``val_fraction`` split: the last episodes of every task are its validation ones).

Windows may be subsampled evenly per task (``--max-windows``; default 0 = all) for the inverse passes; token accuracy
uses every window, as the caches hold them all anyway.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from amplify_wm.config import atomic_write_text, build_config, load_config, to_dict  # noqa: E402
from amplify_wm.data import keys  # noqa: E402
from amplify_wm.data.dataset import DataConfig, WindowDataset, split_episodes  # noqa: E402
from amplify_wm.data.inputs import true_codes  # noqa: E402
from amplify_wm.data.sources import open_reader  # noqa: E402
from amplify_wm.models.encoders import TextEncoderConfig  # noqa: E402
from amplify_wm.models.forward import CODES, IMAGE_FEATURES  # noqa: E402
from amplify_wm.models.tokenizer import (
    MotionTokenizer,  # noqa: E402
    load_tokenizer,  # noqa: E402
)
from amplify_wm.training.trainer import default_collate  # noqa: E402
from policy.experiments import ExperimentConfig  # noqa: E402
from policy.inverse import InverseDynamics  # noqa: E402
from policy.train import TrainInverseConfig, forward_plans, load_forward, make_inverse_inputs  # noqa: E402

log = logging.getLogger("zero_shot_diagnosis")
CONDITIONS = ("true_codes", "plans", "zero_motion", "bc", "zero_action")


# ---------------------------------------------------------------------- 1. windows
def even_subsample(windows: WindowDataset, max_per_task: int | None) -> np.ndarray:
    """Sample indices: per task, at most ``max_per_task`` evenly spaced windows (all if None)."""
    tasks = np.array([windows.task(i) for i in range(len(windows))])
    out = []
    for task in dict.fromkeys(tasks):  # first-seen order
        idx = np.flatnonzero(tasks == task)
        if max_per_task is not None and len(idx) > max_per_task:
            idx = idx[np.round(np.linspace(0, len(idx) - 1, max_per_task)).astype(np.int64)]
        out.append(idx)
    return np.concatenate(out)


@torch.no_grad()
def zero_motion_codes(
    tokenizer: MotionTokenizer, data: DataConfig, split: str, index: np.ndarray, batch_size: int = 64
) -> torch.Tensor:
    """(len(index) l) int64: the tokenizer's codes of every window's first-frame points held still."""
    if tokenizer.config.image_conditioned:
        raise ValueError("zero_motion_codes: an image-conditioned tokenizer needs the frames too (not supported)")
    windows = WindowDataset(data, split, fields=(keys.TRACKS,))
    out = []
    for start in range(0, len(index), batch_size):
        tracks = torch.stack([windows[int(i)][keys.TRACKS] for i in index[start : start + batch_size]])  # (b v h n 2)
        out.append(tokenizer.encode(tracks[:, :, :1].expand_as(tracks).contiguous()))
    windows.close()
    return torch.cat(out)


# ---------------------------------------------------------------------- 2. inverse passes
@torch.no_grad()
def action_errors(
    amplify: InverseDynamics,
    bc: InverseDynamics,
    inputs,
    index: np.ndarray,
    codes: dict[str, torch.Tensor],
    batch_size: int = 64,
) -> tuple[dict, np.ndarray]:
    """Per window and action dim, the summed squared error over valid steps, per condition and space.

    ``codes``: condition -> (len(index) l) codes of the windows ``index``. Returns
    ({condition: {"sq_norm": (w a), "sq_raw": (w a)}}, (w) valid steps per window).
    """
    sums = {c: {"sq_norm": [], "sq_raw": []} for c in CONDITIONS}
    valid_steps = []
    for start in range(0, len(index), batch_size):
        rows = index[start : start + batch_size]
        batch = default_collate([inputs[int(i)] for i in rows])
        actions, mask = batch[keys.ACTIONS], batch[keys.ACTION_MASK]  # (b k a), (b k)
        valid = (amplify.step_weights(mask, len(rows)) > 0).float()  # (b k): the loss's own masking
        target_n = amplify.normalize_actions(actions)  # (b k a) clamped to [-1, 1]
        # The image tokens once per batch for all code conditions (eval mode: no random shift).
        shared = {keys.PROPRIO: batch[keys.PROPRIO], IMAGE_FEATURES: amplify.image_tokens(batch[keys.IMAGES])}
        preds = {
            c: amplify.predict({**shared, CODES: codes[c][start : start + len(rows)]})
            for c in ("true_codes", "plans", "zero_motion")
        }
        preds["bc"] = bc.predict({keys.IMAGES: batch[keys.IMAGES], keys.PROPRIO: batch[keys.PROPRIO]})
        preds["zero_action"] = torch.zeros_like(actions)
        for c, raw in preds.items():  # raw (b k a)
            err_n = (amplify.normalize_actions(raw) - target_n).pow(2) * valid[..., None]
            err_raw = (raw - actions).pow(2) * valid[..., None]
            sums[c]["sq_norm"].append(err_n.sum(1).numpy())  # (b a)
            sums[c]["sq_raw"].append(err_raw.sum(1).numpy())
        valid_steps.append(valid.sum(1).numpy())
    out = {c: {k: np.concatenate(v) for k, v in d.items()} for c, d in sums.items()}
    return out, np.concatenate(valid_steps)


def summarise(errors: dict, valid: np.ndarray, rows: np.ndarray) -> dict:
    """Pooled MSE over the valid steps x action dims of windows ``rows`` (positions into the arrays)."""
    steps = float(valid[rows].sum())
    out = {"windows": int(len(rows)), "valid_steps": int(steps)}
    for c in CONDITIONS:
        per_dim = errors[c]["sq_norm"][rows].sum(0) / max(steps, 1.0)  # (a)
        raw = errors[c]["sq_raw"][rows].sum(0) / max(steps, 1.0)  # (a)
        out[c] = {
            "mse": float(per_dim.mean()),
            "mse_raw": float(raw.mean()),
            "mse_per_dim": [round(float(x), 5) for x in per_dim],
        }
    return out


def token_accuracy(plans: torch.Tensor, true: torch.Tensor, rows: np.ndarray) -> dict:
    hit = (plans[rows] == true[rows]).float()  # (w l)
    return {"windows": int(len(rows)), "mean": float(hit.mean()), "first_code": float(hit[:, 0].mean())}


# ---------------------------------------------------------------------- 3. the groups
def diagnose_group(name: str, data: DataConfig, split: str, models: dict, args, forward_val: float) -> dict:
    t0 = time.time()
    amplify, bc, tokenizer = models["amplify"], models["bc"], models["tokenizer"]
    # 1. Codes of every window: the tokenizer's of the true tracks, the forward model's greedy plans.
    true = true_codes(tokenizer, data, split, args.cache_dir)
    plans = forward_plans(models["forward"], models["forward_fp"], models["text"], data, split, args.cache_dir)
    inputs = make_inverse_inputs(amplify, data, split, None, args.cache_dir)
    windows = inputs.windows
    if len(true) != len(windows) or len(plans) != len(windows):
        raise RuntimeError(f"{name}: {len(true)} codes / {len(plans)} plans for {len(windows)} windows")
    log.info("%s: codes and plans of %d windows ready (%.0f s)", name, len(windows), time.time() - t0)
    # 2. The evaluated windows, and zero-motion codes for them.
    index = even_subsample(windows, args.max_windows)
    codes = {
        "true_codes": true[index],
        "plans": plans[index],
        "zero_motion": zero_motion_codes(tokenizer, data, split, index),
    }
    # 3. The inverse passes.
    errors, valid = action_errors(amplify, bc, inputs, index, codes)
    log.info("%s: %d windows through the inverse models (%.0f s)", name, len(index), time.time() - t0)
    # 4. Per task (and, on the held-out tasks, by the forward model's own split of the episodes).
    with open_reader(
        data.source, data.data, views=data.views, image_size=data.image_size, suite=data.suite, tasks=data.tasks
    ) as reader:  # every episode of the group's tasks, as the forward model split them
        val_refs = {(r.task, r.index) for r in split_episodes(reader.refs(), "val", forward_val)}
    fwd_seen = np.array([(windows.refs[e].task, windows.refs[e].index) not in val_refs for e in windows.index[:, 0]])
    tasks_all = np.array([windows.task(i) for i in range(len(windows))])
    tasks_eval = tasks_all[index]
    out = {"split": split, "windows_total": len(windows), "windows_evaluated": int(len(index)), "tasks": {}}
    for task in dict.fromkeys(tasks_eval):
        rows = np.flatnonzero(tasks_eval == task)
        entry = summarise(errors, valid, rows)
        every = np.flatnonzero(tasks_all == task)
        entry["windows_total"] = int(len(every))
        entry["token_accuracy"] = {"all_windows": token_accuracy(plans, true, every)}
        for label, seen in (("forward_train_episodes", True), ("forward_val_episodes", False)):
            sub = every[fwd_seen[every] == seen]
            if len(sub):  # the training tasks' val episodes are all the forward model's val episodes too
                entry["token_accuracy"][label] = token_accuracy(plans, true, sub)
                if fwd_seen[every].any():  # the action split only where it splits anything
                    entry[f"action_on_{label}"] = summarise(errors, valid, rows[fwd_seen[index[rows]] == seen])
        out["tasks"][task] = entry
    out["pooled"] = summarise(errors, valid, np.arange(len(index)))
    out["pooled"]["token_accuracy"] = token_accuracy(plans, true, np.arange(len(windows)))
    out["mean_over_tasks"] = {c: float(np.mean([t[c]["mse"] for t in out["tasks"].values()])) for c in CONDITIONS}
    windows.close()
    return out


def diagnosis_groups(
    trained: DataConfig, split: dict, experiment_data: dict | None
) -> dict[str, tuple[DataConfig, str]]:
    """The window groups: name -> (data, split).

    ``held_out``: every episode of the held-out tasks, from the experiment's own data (its ``data``
    block, which the evaluation and the forward model read) - not the inverse model's, which for
    play data holds the training tasks only. ``training``: the validation episodes of the inverse
    model's own data. Where the two datasets differ (play data), ``training_demos`` adds the
    training tasks' validation episodes of the experiment's data, so models trained on different
    data are also compared on the same windows.
    """
    own = {"data": trained.data, "tracks": trained.tracks}
    shared = {**own, **{k: v for k, v in (experiment_data or {}).items() if k in own}}
    groups = {
        "held_out": (dataclasses.replace(trained, **shared, tasks=list(split["held_out_tasks"])), "all"),
        "training": (trained, "val"),
    }
    if shared != own:
        groups["training_demos"] = (dataclasses.replace(trained, **shared), "val")
    return groups


def parse_args() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--experiment", default="configs/experiments/zero_shot_cpu.yaml")
    ap.add_argument("--inverse", default="runs/experiments/stages/inverse/ac246de20654985e")
    ap.add_argument("--bc", default="runs/experiments/stages/inverse/7024f1c72761fe7e")
    ap.add_argument("--max-windows", type=int, default=0, help="per task, evenly spaced (0 = all)")
    ap.add_argument("--cache-dir", default="runs/cache")
    ap.add_argument("--out", default="runs/experiments/zero_shot_cpu/diagnosis.json")
    args = ap.parse_args()
    args.max_windows = args.max_windows or None
    return args


def experiment_split(
    args: argparse.Namespace, cfg: TrainInverseConfig, bc_cfg: TrainInverseConfig
) -> tuple[dict, dict]:
    """The experiment preset (after its bases) and its split, checked against the stages' data: the
    same for both models, trained on the split's train tasks (or their first n), none held out."""
    if to_dict(cfg.data) != to_dict(bc_cfg.data):
        raise ValueError(
            f"AMPLIFY and BC were trained on different data: {to_dict(cfg.data)} vs {to_dict(bc_cfg.data)}"
        )
    experiment = to_dict(load_config(ExperimentConfig, args.experiment))  # the preset after its bases
    split = experiment["split"]
    if split is None:
        raise ValueError(f"{args.experiment} has no split: a zero-shot experiment preset is needed")
    trained, listed = list(cfg.data.tasks), list(split["train_tasks"])
    if not trained or trained != listed[: len(trained)]:  # all of them, or the first n (a run's train_tasks: n)
        raise ValueError(
            f"{args.inverse} trained on {trained}, not the experiment's train_tasks {listed} or their first n"
        )
    leaked = sorted(set(trained) & set(split["held_out_tasks"]))
    if leaked:
        raise ValueError(f"{args.inverse} trained on held-out task(s) {leaked}")
    return experiment, split


def load_models(args: argparse.Namespace, cfg: TrainInverseConfig) -> tuple[dict, dict]:
    """The AMPLIFY and BC inverse models, the tokenizer and the forward model, checked against each
    other (as the policy bundle would); also the forward model's saved metadata."""
    amplify = InverseDynamics.from_pretrained(Path(args.inverse) / "model").eval()
    bc = InverseDynamics.from_pretrained(Path(args.bc) / "model").eval()
    if not amplify.use_codes or bc.use_codes:
        raise ValueError("--inverse must read codes (AMPLIFY) and --bc must not")
    if amplify.config.vision.vision_frozen or bc.config.vision.vision_frozen:
        raise ValueError("this script shares one frame pipeline between both models: frozen encoders not supported")
    tokenizer, tok_fp = load_tokenizer(cfg.tokenizer, expect_fingerprint=amplify.tokenizer_fingerprint)
    forward, forward_fp, forward_meta, _ = load_forward(cfg.forward, tok_fp)
    if amplify.config.forward_fingerprint and amplify.config.forward_fingerprint != forward_fp:
        raise ValueError(
            f"{args.inverse} was fine-tuned on plans of forward {amplify.config.forward_fingerprint}, "
            f"{cfg.forward} is {forward_fp}"
        )
    models = {
        "amplify": amplify,
        "bc": bc,
        "tokenizer": tokenizer,
        "tokenizer_fp": tok_fp,
        "forward": forward,
        "forward_fp": forward_fp,
        "text": build_config(TextEncoderConfig, forward_meta["text"]),
    }
    return models, forward_meta


def describe_run(args: argparse.Namespace, cfg: TrainInverseConfig, split: dict, amplify: InverseDynamics) -> dict:
    """What the diagnosis read and how it scores: the head of the JSON."""
    return {
        "command": " ".join(sys.argv),
        "inverse": args.inverse,
        "bc": args.bc,
        "tokenizer": cfg.tokenizer,
        "forward": cfg.forward,
        "train_tasks": list(cfg.data.tasks),
        "held_out_tasks": list(split["held_out_tasks"]),
        "views": list(cfg.data.views),
        "view_samples": cfg.data.view_samples,
        "max_windows_per_task": args.max_windows,
        "action_norm": amplify.config.action_norm,  # none: raw actions lie in [-1, 1], so mse_raw == mse
        "metric": "action MSE over valid chunk steps (pad_mode mask) x action dims, pooled per step; 'mse' in the "
        "model's normalised space (targets clamped to [-1, 1]), 'mse_raw' in raw units; windows evenly "
        "subsampled per task to max_windows_per_task; token accuracy on every window",
        "conditions": {
            "true_codes": "AMPLIFY + tokenizer codes of the true tracks",
            "plans": "AMPLIFY + forward model greedy plans",
            "zero_motion": "AMPLIFY + tokenizer codes of zero motion",
            "bc": "BC (no codes)",
            "zero_action": "predict 0 (scale reference)",
        },
    }


def main() -> None:
    args = parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    t0 = time.time()
    torch.set_grad_enabled(False)
    # 1. The stages, checked against each other (as the policy bundle would).
    cfg = load_config(TrainInverseConfig, Path(args.inverse) / "config.yaml", [])
    bc_cfg = load_config(TrainInverseConfig, Path(args.bc) / "config.yaml", [])
    experiment, split = experiment_split(args, cfg, bc_cfg)
    models, forward_meta = load_models(args, cfg)
    forward_val = float(forward_meta["data"]["val_fraction"])
    # 2. The groups: held-out tasks (every episode, the experiment's data), training tasks (their
    #    validation episodes; on the experiment's data too where the inverse models' is other).
    groups = diagnosis_groups(cfg.data, split, experiment.get("data"))
    result = describe_run(args, cfg, split, models["amplify"])
    result["groups"] = {
        name: diagnose_group(name, data, s, models, args, forward_val) for name, (data, s) in groups.items()
    }
    # 3. The JSON, written whole.
    result["wall_s"] = round(time.time() - t0, 1)
    text = json.dumps(result, indent=1)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(Path(args.out), text + "\n")  # no half-written file: the curve script skips finished points
    print(text)


if __name__ == "__main__":
    main()
