"""``amplify-wm train inverse``: the inverse dynamics model (paper §2.4), or behaviour cloning.

Shape legend: b - batch, v - views, H W - image size, d - proprio dim, k - chunk steps,
a - action dim, l - motion codes, p - image tokens.

Schedule (paper §2.4: "trained on ground truth tokens ... fine-tuned on the predicted outputs
of the forward dynamics model. Both the motion tokenizer and the forward dynamics model are
frozen for this stage"):

1. phase 1, ``train``: on the frozen tokenizer's codes of the true tracks of each window;
2. phase 2, ``finetune_steps`` more steps from phase 1's weights, on the frozen forward
   model's greedy plans for the same windows (computed once, cached).
Behaviour cloning (``model.use_codes false``) is phase 1 without codes; no tokenizer, no forward.

Caches (``cache_dir``), each keyed by what produced it (a change of model, data or split makes
a new file): ``inverse_codes_<key>.h5`` (tokenizer fingerprint, data, split),
``inverse_plans_<key>.h5`` (forward model fingerprint, data, split, greedy), and
``inverse_vision_<key>.h5`` for a frozen image encoder's tokens (its config and weights).

Output folder::

    <out_dir>/
      config.yaml        the resolved TrainInverseConfig
      phase1/            the trainer's folder (checkpoints/, model/, train_log.jsonl, learning_curves.png)
      phase2/            the same, for the fine-tuning on forward-model plans (absent for BC / 0 steps)
      model/             the final model: phase2/model, or phase1/model without fine-tuning

``--resume`` continues whichever phase was interrupted: a finished phase 1 (its model saved at
``train.steps``) is not retrained, and each phase resumes from its own newest checkpoint.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import shutil
from pathlib import Path

import numpy as np
import torch

from amplify_wm.config import ConfigError, build_config, derive_field, save_config, to_dict
from amplify_wm.data import keys
from amplify_wm.data.cache import CachedRows, build_sharded_cache
from amplify_wm.data.dataset import DataConfig, WindowDataset
from amplify_wm.data.hdf5 import open_h5
from amplify_wm.data.inputs import check_data_fits, make_inputs, true_codes
from amplify_wm.data.reader import DataError
from amplify_wm.models.encoders import TextEncoderConfig
from amplify_wm.models.forward import CODES, IMAGE_FEATURES, ForwardModel
from amplify_wm.models.tokenizer import MotionTokenizer, load_tokenizer
from amplify_wm.pretrained import (
    CheckpointError,
    bind_tokenizer,
    commit_dir,
    fingerprint,
    read_model_config,
    resolve_model_dir,
)
from amplify_wm.training.runs import frame_orientation
from amplify_wm.training.trainer import TrainConfig, Trainer, seed_everything, to_device
from policy.inverse import ACTION_RANGE_TOL, InverseConfig, InverseDynamics

log = logging.getLogger(__name__)


@dataclasses.dataclass
class TrainInverseConfig:
    """``amplify-wm train inverse``: inverse dynamics on tokenizer codes, then on forward-model plans."""

    data: DataConfig = dataclasses.field(default_factory=DataConfig)
    tokenizer: str | None = None  # the frozen tokenizer (run folder or model dir); null for BC
    forward: str | None = None  # the frozen forward model for phase 2; null for BC or finetune_steps 0
    # proprio_dim, action_dim, codebook_size, code_length, code_dim and the fingerprints come from
    # the data, tokenizer and forward model (a conflicting value set by hand is an error).
    model: InverseConfig = dataclasses.field(default_factory=InverseConfig)
    train: TrainConfig = dataclasses.field(default_factory=TrainConfig)  # phase 1 (and phase 2's defaults)
    # Phase 2: optimizer steps on the forward model's plans (0 = none), at finetune_lr (null =
    # train.lr); it runs with train's other settings and a warm-up of min(train.warmup_steps,
    # finetune_steps // 10) steps (a fresh optimizer).
    finetune_steps: int = 25_000
    finetune_lr: float | None = None
    cache_dir: str = "runs/cache"
    out_dir: str = "runs/inverse"

    def __post_init__(self):
        if self.finetune_steps < 0:
            raise ValueError(f"finetune_steps must be >= 0, got {self.finetune_steps}")
        if self.finetune_lr is not None and not self.finetune_lr > 0:
            raise ValueError(f"finetune_lr must be > 0 or null, got {self.finetune_lr}")


def check_stages(cfg: TrainInverseConfig) -> None:
    """Which frozen stages the config needs, against which it names; each mismatch a ``ConfigError``."""
    if not cfg.model.use_codes:
        given = [name for name in ("tokenizer", "forward") if getattr(cfg, name)]
        if given or cfg.finetune_steps:
            raise ConfigError(
                "behaviour cloning (model.use_codes false) reads no motion codes: set "
                + ", ".join([f"{n} null" for n in given] + (["finetune_steps 0"] if cfg.finetune_steps else []))
            )
        return
    if not cfg.tokenizer:
        raise ConfigError("model.use_codes is true: set tokenizer to the frozen motion tokenizer's folder")
    if cfg.finetune_steps and not cfg.forward:
        raise ConfigError(
            f"finetune_steps is {cfg.finetune_steps}: set forward to the frozen forward model's "
            "folder (or finetune_steps 0 to train on tokenizer codes only)"
        )


# ---------------------------------------------------------------------- caches
def cache_key(what: dict, state: dict[str, torch.Tensor] | None = None) -> str:
    """16 hex digits of sha256 over a JSON description and (optionally) a model's weights."""
    h = hashlib.sha256(json.dumps(what, sort_keys=True, default=str).encode())
    for name in sorted(state or {}):
        h.update(state[name].detach().cpu().numpy().tobytes())
    return h.hexdigest()[:16]


def _read_codes(path: Path, n: int, what: str) -> torch.Tensor:
    with open_h5(path) as f:
        codes = torch.from_numpy(f[CODES][:])  # (windows l) int64, kept in memory
    if len(codes) != n:
        raise DataError(f"{path}: {len(codes)} {what} for {n} windows; delete the stale cache file")
    return codes


def forward_plans(
    forward: ForwardModel, forward_fp: str, text: TextEncoderConfig, data: DataConfig, split: str, cache_dir: str
) -> torch.Tensor:
    """(windows l) int64: the frozen forward model's greedy plan for every window (cached).

    The forward model's own input pipeline (``make_inputs``: frames or its frozen-encoder cache,
    instruction embeddings) feeds it exactly as in its training and evaluation.
    """
    device = next(forward.parameters()).device
    inputs = make_inputs(forward, data, split, text, cache_dir, tokenizer=None)

    @torch.no_grad()
    def plan(batch: dict) -> torch.Tensor:
        return forward.generate(to_device(batch, device), temperature=0.0)

    key = cache_key({"data": to_dict(data), "split": split, "forward": forward_fp, "plan": "greedy"})
    path = build_sharded_cache(
        Path(cache_dir) / f"inverse_plans_{key}.h5", CODES, inputs, plan, np.int64, batch_size=64
    )
    return _read_codes(path, len(inputs), "plans")


def vision_features(model: InverseDynamics, data: DataConfig, split: str, cache_dir: str) -> Path:
    """A frozen image encoder's tokens of every window's frames, cached once: (windows p c) float16."""
    device = next(model.parameters()).device
    key = cache_key(
        {"data": to_dict(data), "split": split, "vision": to_dict(model.config.vision)}, model.vision.state_dict()
    )
    return build_sharded_cache(
        Path(cache_dir) / f"inverse_vision_{key}.h5",
        IMAGE_FEATURES,
        WindowDataset(data, split, fields=(keys.IMAGES,)),
        lambda batch: model.image_tokens(batch[keys.IMAGES].to(device)),
        np.float16,
    )


class InverseDataset(torch.utils.data.Dataset):
    """Windows with the first frame (or its cached encoder tokens), proprio, the action chunk and its mask, codes."""

    def __init__(self, windows: WindowDataset, codes: torch.Tensor | None, features: Path | None):
        if codes is not None and len(codes) != len(windows):
            raise ValueError(f"{len(codes)} code rows for {len(windows)} windows")
        self.windows, self.codes = windows, codes
        self.features = CachedRows(features, IMAGE_FEATURES) if features is not None else None

    def __len__(self) -> int:
        return len(self.windows)

    def __getitem__(self, i: int) -> dict:
        item = self.windows[i]
        if self.codes is not None:
            item[CODES] = self.codes[i]
        if self.features is not None:
            item[IMAGE_FEATURES] = self.features[i]
        return item


def make_inverse_inputs(
    model: InverseDynamics, data: DataConfig, split: str, codes: torch.Tensor | None, cache_dir: str
) -> InverseDataset:
    """The one input pipeline of the inverse model, for both phases and both splits."""
    frozen = model.config.vision.vision_frozen
    fields = (keys.PROPRIO, keys.ACTIONS) + (() if frozen else (keys.IMAGES,))
    windows = WindowDataset(data, split, fields=fields, action_chunk=model.config.chunk_size)
    features = vision_features(model, data, split, cache_dir) if frozen else None
    return InverseDataset(windows, codes, features)


# ---------------------------------------------------------------------- statistics
def normalization_stats(windows: WindowDataset, action_norm: str) -> dict[str, torch.Tensor]:
    """Proprio mean / std and action min / max over every frame of the split's episodes.

    ``action_norm none``: the bounds are [-1, 1] and the actions must lie there (as Meta-World's
    and LIBERO's do); ``minmax``: the per-dimension min / max of these actions.
    """
    proprio = np.concatenate(windows.proprio)  # (frames d)
    actions = np.concatenate(windows.actions)  # (frames a)
    if action_norm == "none":
        peak = float(np.abs(actions).max())
        if peak > 1 + ACTION_RANGE_TOL:
            raise DataError(
                f"{windows.cfg.data}: training actions reach |a| = {peak:.3f}, outside [-1, 1]; set "
                "model.action_norm minmax to map their range to [-1, 1]"
            )
        low, high = -np.ones(actions.shape[1], np.float32), np.ones(actions.shape[1], np.float32)
    else:
        low, high = actions.min(0), actions.max(0)
    return {
        "proprio_mean": torch.from_numpy(proprio.mean(0)),
        "proprio_std": torch.from_numpy(proprio.std(0)),
        "action_low": torch.from_numpy(low),
        "action_high": torch.from_numpy(high),
    }


# ---------------------------------------------------------------------- model config
def load_forward(path: str, tokenizer_fp: str) -> tuple[ForwardModel, str, dict, Path]:
    """The frozen forward model, its fingerprint and saved metadata; it must read this tokenizer's codes."""
    model_dir = resolve_model_dir(path)
    model = ForwardModel.from_pretrained(model_dir)  # another model type: a CheckpointError from the loader
    meta = read_model_config(model_dir)
    if model.config.tokenizer_fingerprint != tokenizer_fp:
        raise CheckpointError(
            f"the forward model at {model_dir} was trained on the codes of another tokenizer (fingerprint "
            f"{model.config.tokenizer_fingerprint or 'none'}, the tokenizer given has {tokenizer_fp}): its plans "
            "would mean something else to the inverse model; pass the tokenizer it was trained with"
        )
    return model, fingerprint(model_dir), meta, model_dir


def _model_config(
    cfg: TrainInverseConfig, train_windows: WindowDataset, tokenizer: MotionTokenizer | None, tokenizer_fp: str
) -> InverseConfig:
    m = cfg.model
    v = m.vision
    if v.num_views != cfg.data.sample_views or tuple(v.image_size) != tuple(cfg.data.image_size):
        raise ConfigError(
            f"model.vision takes {v.num_views} view(s) of {tuple(v.image_size)}; the data gives "
            f"{cfg.data.sample_views} of {tuple(cfg.data.image_size)} (set model.vision.num_views / "
            "image_size)"
        )
    m = derive_field(m, "proprio_dim", int(train_windows.proprio[0].shape[1]), "model")
    m = derive_field(m, "action_dim", int(train_windows.actions[0].shape[1]), "model")
    if tokenizer is not None:
        m = bind_tokenizer(m, tokenizer, tokenizer_fp, cfg.tokenizer, cfg.data.sample_views, cfg.data.horizon)
    return m


# ---------------------------------------------------------------------- training
def _device() -> torch.device:
    from accelerate import PartialState

    return PartialState(cpu=not torch.cuda.is_available()).device  # caches are encoded on the accelerator


def _finished(phase_dir: Path, steps: int) -> bool:
    """A phase whose final model was saved at ``steps``."""
    cfg_file = phase_dir / "model" / "config.json"
    return cfg_file.is_file() and json.loads(cfg_file.read_text()).get("step") == steps


def _run_phase(
    model: InverseDynamics,
    cfg: TrainInverseConfig,
    train_cfg: TrainConfig,
    phase: int,
    codes: dict[str, torch.Tensor | None],
) -> dict:
    """One phase through the generic trainer, in ``<out_dir>/phase<phase>``."""
    train_set = make_inverse_inputs(model, cfg.data, "train", codes["train"], cfg.cache_dir)
    val_set = (
        make_inverse_inputs(model, cfg.data, "val", codes["val"], cfg.cache_dir) if cfg.data.val_fraction else None
    )
    run_cfg = dataclasses.replace(cfg, model=model.config, train=train_cfg)
    extra = {"data": to_dict(cfg.data), "phase": phase, **frame_orientation(train_set)}
    out = Path(cfg.out_dir) / f"phase{phase}"
    trainer = Trainer(model, train_set, val_set, train_cfg, out, run_config=to_dict(run_cfg), model_extra=extra)
    return trainer.fit()


def _finetune_on_plans(cfg, phase1: Path, plans: dict, forward_fp: str, forward_dir, device) -> dict:
    """Phase 2: the phase-1 model fine-tuned on the frozen forward model's greedy ``plans`` of every split."""
    model = InverseDynamics.from_pretrained(phase1).to(device)
    model.config = dataclasses.replace(model.config, forward_fingerprint=forward_fp, forward_path=str(forward_dir))
    steps = cfg.finetune_steps
    finetune = dataclasses.replace(
        cfg.train,
        steps=steps,
        lr=cfg.finetune_lr or cfg.train.lr,
        warmup_steps=min(cfg.train.warmup_steps, steps // 10),
    )
    return _run_phase(model.train(), cfg, finetune, 2, {**{"val": None}, **plans})


def train_inverse(cfg: TrainInverseConfig) -> dict:
    check_stages(cfg)
    out = Path(cfg.out_dir)
    device = _device()
    # 1. The frozen tokenizer (and forward model) fix what the codes mean.
    tokenizer, tokenizer_fp = load_tokenizer(cfg.tokenizer) if cfg.model.use_codes else (None, "")
    forward = None
    if cfg.model.use_codes and cfg.finetune_steps:
        forward, forward_fp, forward_meta, forward_dir = load_forward(cfg.forward, tokenizer_fp)
        check_data_fits(cfg.data, forward.config.cond, f"train inverse: forward model {forward_dir}")
    # 2. The training split's proprio and actions: the model's input and output sizes, its statistics.
    train_windows = WindowDataset(cfg.data, "train", fields=(keys.PROPRIO, keys.ACTIONS))
    model_cfg = _model_config(cfg, train_windows, tokenizer, tokenizer_fp)
    stats = normalization_stats(train_windows, model_cfg.action_norm)
    cfg = dataclasses.replace(cfg, model=model_cfg)
    out.mkdir(parents=True, exist_ok=True)
    save_config(cfg, out / "config.yaml")
    splits = ("train", "val") if cfg.data.val_fraction else ("train",)
    # 3. Phase 1 on the tokenizer's codes of the true tracks (no codes for behaviour cloning).
    seed_everything(cfg.train.seed)
    model = InverseDynamics(model_cfg)
    model.set_normalization(**stats)
    if tokenizer is not None:
        model.set_code_table(tokenizer.code_table())
        tokenizer.to(device)
    model.to(device)
    n_params = sum(p.numel() for p in model.parameters())
    n_vision = sum(p.numel() for p in model.vision.parameters())
    log.info(
        "inverse dynamics (%s head, %s): %.2fM parameters, %.2fM without the image encoder (paper: 57M without it)",
        model_cfg.head,
        "AMPLIFY" if model_cfg.use_codes else "behaviour cloning",
        n_params / 1e6,
        (n_params - n_vision) / 1e6,
    )
    result = {"out_dir": str(out), "parameters": n_params}
    if cfg.train.resume and _finished(out / "phase1", cfg.train.steps):
        log.info("phase 1 finished before (%s): not retrained", out / "phase1" / "model")
    else:
        codes = {s: true_codes(tokenizer, cfg.data, s, cfg.cache_dir) if tokenizer else None for s in splits}
        result["phase1"] = _run_phase(model, cfg, cfg.train, 1, {**{"val": None}, **codes})
    final = out / "phase1" / "model"
    # 4. Phase 2 on the frozen forward model's greedy plans, from phase 1's weights.
    if forward is not None:
        text = build_config(TextEncoderConfig, forward_meta["text"])
        forward.to(device)
        plans = {s: forward_plans(forward, forward_fp, text, cfg.data, s, cfg.cache_dir) for s in splits}
        del forward  # its plans are cached; phase 2 needs the memory
        result["phase2"] = _finetune_on_plans(cfg, final, plans, forward_fp, forward_dir, device)
        final = out / "phase2" / "model"
    # 5. The final model where every consumer looks for it.
    _publish(final, out / "model")
    return {**result, "model": str(out / "model")}


def _publish(src: Path, final: Path) -> None:
    """Copy a phase's model folder to ``final`` atomically (a temporary copy, then rename); main process only."""
    from accelerate import PartialState

    state = PartialState(cpu=not torch.cuda.is_available())
    if state.is_main_process:
        tmp = final.with_name(f".{final.name}.partial")
        shutil.rmtree(tmp, ignore_errors=True)
        shutil.copytree(src, tmp)
        commit_dir(tmp, final)
    state.wait_for_everyone()
