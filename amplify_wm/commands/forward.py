"""``amplify-wm train forward``, ``train regressor``, ``eval forward`` and ``predict-tracks``.

Shape legend: b - batch, v - views, t - track frames, n - points, l - codes.

Both models are trained and scored on the same inputs, from the one input pipeline
(``amplify_wm.data.inputs.make_inputs``, with its caches); ``predict-tracks`` plans from one image
with ``amplify_wm.planning.plan_tracks``.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from pathlib import Path

import numpy as np
import torch

from amplify_wm.config import atomic_write_text, build_config, derive_field, to_dict
from amplify_wm.data import keys
from amplify_wm.data.dataset import DataConfig
from amplify_wm.data.inputs import check_data_fits, make_inputs, text_embeddings
from amplify_wm.errors import InputError
from amplify_wm.metrics import TrackScores
from amplify_wm.models.encoders import TextEncoderConfig, make_text_encoder, resolve_text_config
from amplify_wm.models.forward import CODES, ForwardConfig, ForwardModel, RegressorConfig, TrackRegressor
from amplify_wm.models.tokenizer import MotionTokenizer, load_tokenizer
from amplify_wm.planning import load_rgb, plan_tracks
from amplify_wm.pretrained import CheckpointError, bind_tokenizer, load_model
from amplify_wm.tracks.classes import Decoding
from amplify_wm.tracks.viz import tracks_gif
from amplify_wm.training.runs import resolve_device, train_stage
from amplify_wm.training.trainer import TrainConfig, default_collate, seed_everything, to_device

log = logging.getLogger(__name__)


# ---------------------------------------------------------------------- tokenizer identity

# ---------------------------------------------------------------------- data


# ---------------------------------------------------------------------- training
@dataclasses.dataclass
class TrainForwardConfig:
    """``amplify-wm train forward``: the forward dynamics model on a frozen tokenizer's codes."""

    data: DataConfig = dataclasses.field(default_factory=DataConfig)
    tokenizer: str = "runs/tokenizer/tiny"  # the frozen tokenizer (run folder or model dir)
    text: TextEncoderConfig = dataclasses.field(default_factory=TextEncoderConfig)
    # codebook_size, code_length and tokenizer_* are taken from the tokenizer, cond.text_dim from
    # the text encoder (a conflicting value set by hand is an error).
    model: ForwardConfig = dataclasses.field(default_factory=ForwardConfig)
    train: TrainConfig = dataclasses.field(default_factory=TrainConfig)
    cache_dir: str = "runs/cache"
    out_dir: str = "runs/forward"


@dataclasses.dataclass
class TrainRegressorConfig:
    """``amplify-wm train regressor``: the pixel-space regression baseline on the same data."""

    data: DataConfig = dataclasses.field(default_factory=DataConfig)
    text: TextEncoderConfig = dataclasses.field(default_factory=TextEncoderConfig)
    model: RegressorConfig = dataclasses.field(default_factory=RegressorConfig)  # horizon from data
    train: TrainConfig = dataclasses.field(default_factory=TrainConfig)
    cache_dir: str = "runs/cache"
    out_dir: str = "runs/regressor"


def _text_dim(text_cfg: TextEncoderConfig) -> int:
    return make_text_encoder(text_cfg).dim


def train_forward(cfg: TrainForwardConfig) -> dict:
    # 1. The frozen tokenizer fixes the vocabulary; the data must fit both models.
    cfg = dataclasses.replace(cfg, text=resolve_text_config(cfg.text))  # auto -> t5 or minilm, as stored
    tokenizer, fp = load_tokenizer(cfg.tokenizer)
    cond = derive_field(cfg.model.cond, "text_dim", _text_dim(cfg.text), "model.cond")
    model_cfg = bind_tokenizer(
        dataclasses.replace(cfg.model, cond=cond), tokenizer, fp, cfg.tokenizer, cfg.data.sample_views, cfg.data.horizon
    )
    check_data_fits(cfg.data, model_cfg.cond, "train forward")
    cfg = dataclasses.replace(cfg, model=model_cfg)
    # 2. Model (seeded), then its inputs (the frozen-encoder cache needs the model's encoder).
    seed_everything(cfg.train.seed)
    model = ForwardModel(model_cfg)
    if model_cfg.code_inputs == "tokenizer":
        model.set_code_table(tokenizer.code_table())
    return _fit(model, cfg, tokenizer, "forward (paper: 70M)")


def train_regressor(cfg: TrainRegressorConfig) -> dict:
    cfg = dataclasses.replace(cfg, text=resolve_text_config(cfg.text))  # auto -> t5 or minilm, as stored
    cond = derive_field(cfg.model.cond, "text_dim", _text_dim(cfg.text), "model.cond")
    model_cfg = derive_field(dataclasses.replace(cfg.model, cond=cond), "horizon", cfg.data.horizon, "model")
    check_data_fits(cfg.data, model_cfg.cond, "train regressor")
    cfg = dataclasses.replace(cfg, model=model_cfg)
    seed_everything(cfg.train.seed)
    return _fit(TrackRegressor(model_cfg), cfg, None, "track regressor")


def _fit(model, cfg, tokenizer: MotionTokenizer | None, what: str) -> dict:
    """Inputs of both splits through the one pipeline, then the generic trainer."""
    from accelerate import PartialState

    device = PartialState(cpu=not torch.cuda.is_available()).device  # caches are encoded on the accelerator
    model.to(device)
    if tokenizer is not None:
        tokenizer.to(device)
    train_set = make_inputs(model, cfg.data, "train", cfg.text, cfg.cache_dir, tokenizer)
    val_set = make_inputs(model, cfg.data, "val", cfg.text, cfg.cache_dir, tokenizer) if cfg.data.val_fraction else None
    n_params = sum(p.numel() for p in model.parameters())
    log.info("%s: %.2fM parameters, %d train windows", what, n_params / 1e6, len(train_set))
    return train_stage(model, train_set, val_set, cfg, {"data": to_dict(cfg.data), "text": to_dict(cfg.text)})


# ---------------------------------------------------------------------- evaluation
@dataclasses.dataclass
class EvalForwardConfig:
    """``amplify-wm eval forward``: predicted tracks vs ground truth, with baselines in the same run."""

    checkpoint: str = "runs/forward/tiny"  # forward model (run folder or model dir)
    baseline: str | None = "runs/regressor/tiny"  # regression baseline; None = zero motion only
    tokenizer: str | None = None  # default: the path recorded in the forward model (fingerprint-checked)
    data: DataConfig | None = None  # default: the data the forward model was trained with
    split: str = "val"
    batch_size: int = 32
    max_batches: int | None = None
    temperature: float = 0.0  # the main plan ("amplify"): 0 = greedy (the paper's setting)
    top_k: int | None = None
    # Also score sampled plans ("amplify_sampled") in the same run, at this temperature / top-k
    # (null = skip them).
    sample_temperature: float | None = 1.0
    sample_top_k: int | None = None
    # How the tokenizer's classes become tracks (argmax | expected | expected_moving); null = the
    # tokenizer's own. When it is not argmax, the main plan decoded by argmax (the paper's) is
    # scored beside it as "amplify_argmax".
    decode: Decoding | None = None
    seed: int = 0
    cache_dir: str = "runs/cache"
    out: str | None = None  # default: <run>/eval_forward_<split>.json
    gif: bool = True
    device: str = "auto"

    def __post_init__(self):
        if self.split not in ("val", "train", "all"):
            raise ValueError(f"split must be val, train or all, got {self.split!r}")
        if self.sample_temperature is not None and not self.sample_temperature > 0:
            raise ValueError(
                f"sample_temperature must be > 0 (or null to skip sampled plans), got {self.sample_temperature}"
            )


def _eval_models(cfg: EvalForwardConfig):
    """The forward model, the tokenizer it was trained on and the baseline, on the device; the data and
    text encoder they are scored with."""
    model, meta, model_dir = load_model(cfg.checkpoint, ForwardModel)
    tokenizer, _ = load_tokenizer(cfg.tokenizer or model.config.tokenizer_path, model.config.tokenizer_fingerprint)
    data = cfg.data or build_config(DataConfig, meta["data"])
    text_cfg = build_config(TextEncoderConfig, meta["text"])
    check_data_fits(data, model.config.cond, str(model_dir))
    baseline = None
    if cfg.baseline:
        baseline, bmeta, _ = load_model(cfg.baseline, TrackRegressor)
        check_data_fits(data, baseline.config.cond, cfg.baseline)
        if bmeta["text"] != meta["text"]:
            raise CheckpointError(f"{cfg.baseline} uses another text encoder than {model_dir}")
    tokenizer.use_decoding(cfg.decode)
    device = resolve_device(cfg.device)
    for m in (model, tokenizer, baseline):
        if m is not None:
            m.to(device)
    return model, tokenizer, baseline, model_dir, data, text_cfg, device


def _score_plans(cfg: EvalForwardConfig, model, tokenizer, baseline, inputs, base_inputs, plans, scores, device):
    """Every plan of every batch decoded and scored beside zero motion and the baseline; the summed
    per-window token accuracy of each plan."""
    gen = torch.Generator(device=device).manual_seed(cfg.seed)
    token_hits = {name: 0.0 for name in plans}
    for i, start in enumerate(range(0, len(inputs), cfg.batch_size)):
        if cfg.max_batches is not None and i >= cfg.max_batches:
            break
        idx = list(range(start, min(start + cfg.batch_size, len(inputs))))
        batch = to_device(default_collate([inputs[j] for j in idx]), device)
        tracks = batch[keys.TRACKS]  # (b v t n 2)
        preds = {"zero_motion": tracks[:, :, :1].expand_as(tracks)}
        for name, (temperature, top_k) in plans.items():
            codes = model.generate(batch, temperature=temperature, top_k=top_k, generator=gen)
            # The main plan by the paper's argmax too, when the tokenizer decodes another way.
            beside = name == "amplify" and tokenizer.config.decode != "argmax"
            decoded = tokenizer.decode_each(codes, tracks[:, :, 0], (None, "argmax") if beside else (None,))
            preds[name] = decoded[None]
            if beside:
                preds["amplify_argmax"] = decoded["argmax"]
            token_hits[name] += float((codes == batch[CODES]).float().sum(1).div(codes.shape[1]).sum())
        if baseline:
            bbatch = to_device(default_collate([base_inputs[j] for j in idx]), device)
            preds["regression"] = baseline.predict(bbatch, tracks[:, :, 0])
        scores.add(tracks, preds, [inputs.windows.task(j) for j in idx], [inputs.windows.episode(j) for j in idx])
    return token_hits


@torch.no_grad()
def eval_forward(cfg: EvalForwardConfig) -> dict:
    # 1. Models: the forward model, the tokenizer it was trained on, the baseline.
    model, tokenizer, baseline, model_dir, data, text_cfg, device = _eval_models(cfg)
    # 2. Inputs through the same pipeline as training (forward model's cache; baseline's own).
    inputs = make_inputs(model, data, cfg.split, text_cfg, cfg.cache_dir, tokenizer)
    base_inputs = make_inputs(baseline, data, cfg.split, text_cfg, cfg.cache_dir, None) if baseline else None
    # 3. The plans (greedy, and sampled unless switched off), scored beside zero motion and the baseline.
    plans = {"amplify": (cfg.temperature, cfg.top_k)}
    if cfg.sample_temperature is not None:
        plans["amplify_sampled"] = (cfg.sample_temperature, cfg.sample_top_k)
    scores = TrackScores(tuple(data.image_size))
    token_hits = _score_plans(cfg, model, tokenizer, baseline, inputs, base_inputs, plans, scores, device)
    if not scores.windows:
        raise InputError(f"split {cfg.split!r} has no windows")
    n = scores.windows[TrackScores.ALL]
    result = {
        "checkpoint": str(model_dir),
        "split": cfg.split,
        "episodes": len(inputs.windows.refs),
        "plans": {name: {"temperature": t, "top_k": k} for name, (t, k) in plans.items()},
        "decode": tokenizer.config.decode,
        "token_accuracy": token_hits["amplify"] / n,
        **({"token_accuracy_sampled": token_hits["amplify_sampled"] / n} if "amplify_sampled" in plans else {}),
        **scores.result(),
        "paper_libero": {
            "amplify": {"mse": 0.006, "pixel_accuracy": 0.629, "delta_auc": 0.913},
            "atm": {"mse": 0.022, "pixel_accuracy": 0.250, "delta_auc": 0.767},
        },
    }
    if baseline:
        result["regression_mse_over_amplify_mse"] = result["regression"]["mse"] / max(result["amplify"]["mse"], 1e-12)
    # The greedy plans against each baseline, paired by held-out episode: the evaluation's own noise.
    refs = inputs.windows.refs
    result["per_episode"] = [{**e, "name": refs[e["episode"]].name} for e in scores.per_episode()]
    if len(result["per_episode"]) >= 2:
        others = ["zero_motion", *(["regression"] if baseline else [])]
        result["paired_moving"] = {f"amplify_minus_{b}": scores.paired("amplify", b) for b in others}
    # 4. The JSON (and a GIF of the plans).
    out = Path(cfg.out) if cfg.out else model_dir.parent / f"eval_forward_{cfg.split}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    if cfg.gif:
        result["gif"] = str(
            _prediction_gif(model, tokenizer, baseline, inputs, base_inputs, out.with_suffix(".gif"), device)
        )
    atomic_write_text(out, json.dumps(result, indent=2))
    result["out"] = str(out)
    return result


def _prediction_gif(model, tokenizer, baseline, inputs, base_inputs, path: Path, device, max_tasks: int = 4) -> Path:
    """True, AMPLIFY-predicted and regressed tracks over one held-out episode of each of ``max_tasks`` tasks."""

    def predict(idx: list[int]) -> dict[str, np.ndarray]:
        batch = to_device(default_collate([inputs[j] for j in idx]), device)
        start = batch[keys.TRACKS][:, :, 0]
        panels = {"amplify": tokenizer.decode(model.generate(batch), start)[:, 0].cpu().numpy()}
        if baseline is not None:
            bbatch = to_device(default_collate([base_inputs[j] for j in idx]), device)
            panels["regression"] = baseline.predict(bbatch, start)[:, 0].cpu().numpy()
        return panels

    return tracks_gif(inputs.windows, predict, path, max_tasks)


# ---------------------------------------------------------------------- one picture
@dataclasses.dataclass
class PredictTracksConfig:
    """``amplify-wm predict-tracks --image x.png --prompt "open the drawer"``: draw a predicted motion plan."""

    checkpoint: str = "runs/forward/tiny"
    image: str = ""  # an RGB PNG/JPEG of the model's image size (one view)
    prompt: str = ""
    tokenizer: str | None = None
    out: str = "predicted_tracks.png"
    temperature: float = 0.0
    top_k: int | None = None
    seed: int = 0
    scale: int = 3
    cache_dir: str = "runs/cache"
    device: str = "auto"


@torch.no_grad()
def predict_tracks(cfg: PredictTracksConfig) -> dict:
    from PIL import Image

    from amplify_wm.tracks.viz import draw_tracks

    if not cfg.prompt.strip():
        raise InputError("--prompt is empty: the forward model is conditioned on an instruction")
    if not cfg.image:
        raise InputError("--image is required")
    model, meta, model_dir = load_model(cfg.checkpoint, ForwardModel)
    if model.config.cond.num_views != 1:
        raise InputError(f"{model_dir} takes {model.config.cond.num_views} views; predict-tracks draws one image")
    tokenizer, _ = load_tokenizer(cfg.tokenizer or model.config.tokenizer_path, model.config.tokenizer_fingerprint)
    device = resolve_device(cfg.device)
    model.to(device), tokenizer.to(device)
    size = tuple(model.config.cond.image_size)
    image = load_rgb(cfg.image, size)
    text = text_embeddings(build_config(TextEncoderConfig, meta["text"]), [cfg.prompt], cfg.cache_dir)[cfg.prompt]
    gen = torch.Generator(device=device).manual_seed(cfg.seed)
    codes, tracks = plan_tracks(model, tokenizer, image, text, cfg.temperature, cfg.top_k, gen)
    drawn = draw_tracks(image, tracks, None, image_size=size, scale=cfg.scale)
    out = Path(cfg.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(drawn).save(out)
    return {"out": str(out), "codes": codes.tolist(), "prompt": cfg.prompt}
