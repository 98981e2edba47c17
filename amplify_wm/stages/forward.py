"""``amplify-wm train forward``, ``train regressor``, ``eval forward`` and ``predict-tracks``.

Shape legend: b - batch, v - views, t - track frames, n - points, l - codes, p - image tokens.

Both models see the same inputs, built by one function for training and evaluation
(``ForwardDataset``): the window's frame (or its cached frozen-encoder tokens), the cached
instruction embedding, the frozen tokenizer's codes and the ground-truth tracks.

Caches (``cache_dir``), each keyed by what produced it, so a change of encoder, tokenizer or data
makes a new one instead of reusing a stale one:
- instruction embeddings: one safetensors file per text encoder;
- frozen image tokens: one HDF5 file per (vision encoder weights, data, split);
- tokenizer codes: one HDF5 file per (tokenizer weights, data, split).
Codes and image tokens are encoded on the accelerator, each process its share, and joined into
one file written atomically (``build_sharded_cache``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
from pathlib import Path

import numpy as np
import torch

from amplify_wm.config import atomic_write_text, build_config, derive_field, to_dict
from amplify_wm.data import keys
from amplify_wm.data.cache import CachedRows, build_sharded_cache
from amplify_wm.data.dataset import DataConfig, WindowDataset
from amplify_wm.data.hdf5 import open_h5
from amplify_wm.encoders import TextEmbeddingCache, TextEncoderConfig, make_text_encoder, resolve_text_config
from amplify_wm.errors import InputError, InputNotFound
from amplify_wm.forward import CODES, IMAGE_FEATURES, TEXT_EMB, ConditioningConfig, ForwardConfig, ForwardModel, \
    RegressorConfig, TrackRegressor  # fmt: skip
from amplify_wm.metrics import TrackScores
from amplify_wm.stages.common import fingerprint, resolve_device, tracks_gif, train_stage
from amplify_wm.stages.tokenizer import resolve_model_dir
from amplify_wm.tokenizer import MotionTokenizer
from amplify_wm.training.checkpoint import CheckpointError, read_model_config
from amplify_wm.training.trainer import TrainConfig, default_collate, seed_everything

log = logging.getLogger(__name__)


# ---------------------------------------------------------------------- tokenizer identity
def load_tokenizer(path: str | Path, expect_fingerprint: str | None = None) -> tuple[MotionTokenizer, str]:
    model_dir = resolve_model_dir(path)
    meta = read_model_config(model_dir)
    if meta["model_type"] != MotionTokenizer.model_type:
        raise CheckpointError(f"{model_dir} holds a {meta['model_type']!r} model, not a tokenizer")
    fp = fingerprint(model_dir)
    if expect_fingerprint and fp != expect_fingerprint:
        raise CheckpointError(
            f"the tokenizer at {model_dir} (fingerprint {fp}) is not the one this model was trained on "
            f"({expect_fingerprint}): its codes would mean something else; pass --tokenizer with the right one"
        )
    return MotionTokenizer.from_pretrained(model_dir).eval(), fp


# ---------------------------------------------------------------------- data
def check_data_fits(data: DataConfig, cond: ConditioningConfig, where: str) -> None:
    problems = []
    if data.sample_views != cond.num_views:
        problems.append(f"data.views {data.views} ({data.sample_views} per sample) vs model num_views {cond.num_views}")
    if tuple(data.image_size) != tuple(cond.image_size):
        problems.append(f"data.image_size {tuple(data.image_size)} vs model image_size {tuple(cond.image_size)}")
    if problems:
        raise CheckpointError(f"{where}: the data does not match the model: " + "; ".join(problems))


def cache_key(what: dict, state: dict[str, torch.Tensor] | None = None) -> str:
    """16 hex digits of sha256 over a JSON description and (optionally) a model's weights."""
    h = hashlib.sha256(json.dumps(what, sort_keys=True, default=str).encode())
    for name in sorted(state or {}):  # the weights, so another init or another training is another cache
        h.update(state[name].detach().cpu().numpy().tobytes())
    return h.hexdigest()[:16]


class ForwardDataset(torch.utils.data.Dataset):
    """A ``WindowDataset`` plus codes, instruction embeddings and (optionally) cached image tokens."""

    def __init__(self, windows: WindowDataset, codes: torch.Tensor | None, text: dict[str, torch.Tensor],
                 features: Path | None):  # fmt: skip
        self.windows, self.codes, self.text = windows, codes, text
        self.features = CachedRows(features, IMAGE_FEATURES) if features is not None else None

    def __len__(self) -> int:
        return len(self.windows)

    def __getitem__(self, i: int) -> dict:
        item = self.windows[i]
        instruction = item.pop(keys.INSTRUCTION)
        item[TEXT_EMB] = self.text[instruction]
        if self.codes is not None:
            item[CODES] = self.codes[i]
        if self.features is not None:
            item.pop(keys.IMAGES, None)
            item[IMAGE_FEATURES] = self.features[i]
        return item


def text_embeddings(text_cfg: TextEncoderConfig, instructions: list[str], cache_dir: str) -> dict[str, torch.Tensor]:
    """Embeddings of the distinct instructions, from (and into) the on-disk cache."""
    encoder = make_text_encoder(text_cfg)
    name = hashlib.sha256(encoder.signature.encode()).hexdigest()[:16]
    cache = TextEmbeddingCache(encoder, Path(cache_dir) / f"text_{name}.safetensors")
    distinct = sorted(set(instructions))
    return dict(zip(distinct, cache.get(distinct)))


@torch.no_grad()
def encode_codes(tokenizer: MotionTokenizer, batch: dict) -> torch.Tensor:
    device = next(tokenizer.parameters()).device
    images = batch.get(keys.IMAGES) if tokenizer.config.image_conditioned else None
    return tokenizer.encode(batch[keys.TRACKS].to(device), None if images is None else images.to(device))


def make_inputs(model, data: DataConfig, split: str, text_cfg: TextEncoderConfig, cache_dir: str,
                tokenizer: MotionTokenizer | None) -> ForwardDataset:  # fmt: skip
    """The one input pipeline of both models, for training and evaluation alike.

    Caches under ``cache_dir``, each keyed by what produced it: instruction embeddings; the
    frozen tokenizer's codes; a frozen encoder's image tokens. Codes and image tokens are
    computed on the models' device, every process encoding its share (``build_sharded_cache``).
    """
    from accelerate import PartialState

    cond = model.cond.cfg
    need_images = not cond.vision_frozen or (tokenizer is not None and tokenizer.config.image_conditioned)
    fields = (keys.TRACKS, keys.VIS, keys.INSTRUCTION) + ((keys.IMAGES,) if need_images else ())
    windows = WindowDataset(data, split, fields=fields)
    with PartialState(cpu=not torch.cuda.is_available()).main_process_first():  # a few texts: one process
        text = text_embeddings(text_cfg, windows.instructions, cache_dir)
    where = {"data": to_dict(data), "split": split}
    codes = None
    if tokenizer is not None:
        key = cache_key({**where, "tokenizer": to_dict(tokenizer.config)}, tokenizer.state_dict())
        tok_fields = (keys.TRACKS, keys.IMAGES) if tokenizer.config.image_conditioned else (keys.TRACKS,)
        path = build_sharded_cache(Path(cache_dir) / f"codes_{key}.h5", CODES, WindowDataset(data, split, tok_fields),
                                   lambda batch: encode_codes(tokenizer, batch), np.int64, batch_size=64)  # fmt: skip
        with open_h5(path) as f:
            codes = torch.from_numpy(f[CODES][:])  # (windows l) int64: 8 bytes per code, kept in memory
    features = None
    if cond.vision_frozen:  # a frozen encoder gives the same tokens every epoch: compute them once
        key = cache_key({**where, "cond": to_dict(cond)}, model.cond.vision.state_dict())
        device = next(model.parameters()).device
        # Frames are read only to fill the cache; training then reads the tokens.
        features = build_sharded_cache(Path(cache_dir) / f"vision_{key}.h5", IMAGE_FEATURES,
                                       WindowDataset(data, split, fields=(keys.IMAGES,)),
                                       lambda batch: model.cond.image_tokens(batch[keys.IMAGES].to(device)),
                                       np.float16)  # fmt: skip
    return ForwardDataset(windows, codes, text, features)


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
    tcfg = tokenizer.config
    if cfg.data.sample_views != tcfg.num_views or cfg.data.horizon != tcfg.horizon:
        raise CheckpointError(f"the tokenizer at {cfg.tokenizer} takes {tcfg.num_views} views x {tcfg.horizon} "
                              f"frames; data has {cfg.data.sample_views} x {cfg.data.horizon}")  # fmt: skip
    cond = derive_field(cfg.model.cond, "text_dim", _text_dim(cfg.text), "model.cond")
    model_cfg = dataclasses.replace(cfg.model, cond=cond)
    model_cfg = derive_field(model_cfg, "codebook_size", tokenizer.codebook_size, "model")
    model_cfg = derive_field(model_cfg, "code_length", tcfg.codes, "model")
    model_cfg = derive_field(model_cfg, "code_dim", tcfg.hidden, "model")
    model_cfg = dataclasses.replace(model_cfg, tokenizer_path=str(resolve_model_dir(cfg.tokenizer)),
                                    tokenizer_fingerprint=fp)  # fmt: skip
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
    seed: int = 0
    cache_dir: str = "runs/cache"
    out: str | None = None  # default: <run>/eval_forward_<split>.json
    gif: bool = True
    device: str = "auto"

    def __post_init__(self):
        if self.split not in ("val", "train", "all"):
            raise ValueError(f"split must be val, train or all, got {self.split!r}")
        if self.sample_temperature is not None and not self.sample_temperature > 0:
            raise ValueError(f"sample_temperature must be > 0 (or null to skip sampled plans), got {self.sample_temperature}")


def _load(path: str, cls):
    model_dir = resolve_model_dir(path)
    meta = read_model_config(model_dir)
    if meta["model_type"] != cls.model_type:
        raise CheckpointError(f"{model_dir} holds a {meta['model_type']!r} model, expected {cls.model_type!r}")
    return cls.from_pretrained(model_dir).eval(), meta, model_dir


@torch.no_grad()
def eval_forward(cfg: EvalForwardConfig) -> dict:
    # 1. Models: the forward model, the tokenizer it was trained on, the baseline.
    model, meta, model_dir = _load(cfg.checkpoint, ForwardModel)
    tokenizer, _ = load_tokenizer(cfg.tokenizer or model.config.tokenizer_path, model.config.tokenizer_fingerprint)
    data = cfg.data or build_config(DataConfig, meta["data"])
    text_cfg = build_config(TextEncoderConfig, meta["text"])
    check_data_fits(data, model.config.cond, str(model_dir))
    baseline = None
    if cfg.baseline:
        baseline, bmeta, _ = _load(cfg.baseline, TrackRegressor)
        check_data_fits(data, baseline.config.cond, cfg.baseline)
        if bmeta["text"] != meta["text"]:
            raise CheckpointError(f"{cfg.baseline} uses another text encoder than {model_dir}")
    device = resolve_device(cfg.device)
    for m in (model, tokenizer, baseline):
        if m is not None:
            m.to(device)
    # 2. Inputs through the same pipeline as training (forward model's cache; baseline's own).
    inputs = make_inputs(model, data, cfg.split, text_cfg, cfg.cache_dir, tokenizer)
    base_inputs = make_inputs(baseline, data, cfg.split, text_cfg, cfg.cache_dir, None) if baseline else None
    gen = torch.Generator(device=device).manual_seed(cfg.seed)
    scores = TrackScores(tuple(data.image_size))
    plans = {"amplify": (cfg.temperature, cfg.top_k)}
    if cfg.sample_temperature is not None:
        plans["amplify_sampled"] = (cfg.sample_temperature, cfg.sample_top_k)
    token_hits = {name: 0.0 for name in plans}
    for i, start in enumerate(range(0, len(inputs), cfg.batch_size)):
        if cfg.max_batches is not None and i >= cfg.max_batches:
            break
        idx = list(range(start, min(start + cfg.batch_size, len(inputs))))
        batch = _to(default_collate([inputs[j] for j in idx]), device)
        tracks = batch[keys.TRACKS]  # (b v t n 2)
        preds = {"zero_motion": tracks[:, :, :1].expand_as(tracks)}
        for name, (temperature, top_k) in plans.items():
            codes = model.generate(batch, temperature=temperature, top_k=top_k, generator=gen)
            preds[name] = tokenizer.decode(codes, tracks[:, :, 0])
            token_hits[name] += float((codes == batch[CODES]).float().sum(1).div(codes.shape[1]).sum())
        if baseline:
            bbatch = _to(default_collate([base_inputs[j] for j in idx]), device)
            preds["regression"] = baseline.predict(bbatch, tracks[:, :, 0])
        scores.add(tracks, preds, [inputs.windows.task(j) for j in idx])
    if not scores.windows:
        raise InputError(f"split {cfg.split!r} has no windows")
    n = scores.windows[TrackScores.ALL]
    result = {"checkpoint": str(model_dir), "split": cfg.split, "episodes": len(inputs.windows.refs),
              "plans": {name: {"temperature": t, "top_k": k} for name, (t, k) in plans.items()},
              "token_accuracy": token_hits["amplify"] / n,
              **({"token_accuracy_sampled": token_hits["amplify_sampled"] / n} if "amplify_sampled" in plans else {}),
              **scores.result(),
              "paper_libero": {"amplify": {"mse": 0.006, "pixel_accuracy": 0.629, "delta_auc": 0.913},
                               "atm": {"mse": 0.022, "pixel_accuracy": 0.250, "delta_auc": 0.767}}}  # fmt: skip
    if baseline:
        result["regression_mse_over_amplify_mse"] = result["regression"]["mse"] / max(result["amplify"]["mse"], 1e-12)
    out = Path(cfg.out) if cfg.out else model_dir.parent / f"eval_forward_{cfg.split}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    if cfg.gif:
        result["gif"] = str(_prediction_gif(model, tokenizer, baseline, inputs, base_inputs, out.with_suffix(".gif"),
                                            device))  # fmt: skip
    atomic_write_text(out, json.dumps(result, indent=2))
    result["out"] = str(out)
    return result


def _to(batch: dict, device) -> dict:
    return {k: v.to(device) if isinstance(v, torch.Tensor) else v for k, v in batch.items()}


def _prediction_gif(model, tokenizer, baseline, inputs, base_inputs, path: Path, device, max_tasks: int = 4) -> Path:
    """True, AMPLIFY-predicted and regressed tracks over one held-out episode of each of ``max_tasks`` tasks."""

    def predict(idx: list[int]) -> dict[str, np.ndarray]:
        batch = _to(default_collate([inputs[j] for j in idx]), device)
        start = batch[keys.TRACKS][:, :, 0]
        panels = {"amplify": tokenizer.decode(model.generate(batch), start)[:, 0].cpu().numpy()}
        if baseline is not None:
            bbatch = _to(default_collate([base_inputs[j] for j in idx]), device)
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


def load_rgb(path: str, image_size: tuple[int, int]) -> np.ndarray:
    """An RGB image file as (H W 3) uint8, refusing other sizes and non-RGB files."""
    from PIL import Image

    p = Path(path)
    if not p.is_file():
        raise InputNotFound(f"image not found: {p}")
    with Image.open(p) as im:
        if im.mode != "RGB":
            raise InputError(f"{p} is a {im.mode} image; expected 3-channel RGB (convert it first, "
                             "e.g. PIL's .convert('RGB'))")  # fmt: skip
        arr = np.array(im)  # a writable copy
    if tuple(arr.shape[:2]) != tuple(image_size):
        raise InputError(f"{p} is {arr.shape[0]}x{arr.shape[1]} (H x W); the model takes {image_size[0]}x"
                         f"{image_size[1]}: resize it the way the training frames were made")  # fmt: skip
    return arr


@torch.no_grad()
def predict_tracks(cfg: PredictTracksConfig) -> dict:
    from PIL import Image

    from amplify_wm.tracks.viz import draw_tracks

    if not cfg.prompt.strip():
        raise InputError("--prompt is empty: the forward model is conditioned on an instruction")
    if not cfg.image:
        raise InputError("--image is required")
    model, meta, model_dir = _load(cfg.checkpoint, ForwardModel)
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


@torch.no_grad()
def plan_tracks(model: ForwardModel, tokenizer: MotionTokenizer, image: np.ndarray, text: torch.Tensor,
                temperature: float = 0.0, top_k: int | None = None,
                generator: torch.Generator | None = None) -> tuple[torch.Tensor, np.ndarray]:  # fmt: skip
    """One view's motion plan: the forward model's codes (l) for ``image`` (H W 3) uint8 and the
    instruction embedding ``text`` (e), and the tokenizer's decoding of them from the query grid,
    tracks (t n 2) normalised (row, col). Greedy at temperature 0 (the paper's setting)."""
    from amplify_wm.tracks.grid import grid_points

    device = next(model.parameters()).device
    batch = {keys.IMAGES: torch.from_numpy(image)[None, None].to(device), TEXT_EMB: text[None].to(device)}
    codes = model.generate(batch, temperature=temperature, top_k=top_k, generator=generator)  # (1 l)
    n = tokenizer.config.num_points
    start = torch.from_numpy(grid_points(int(round(n**0.5))))[None, None].to(device)  # (1 1 n 2)
    tracks = tokenizer.decode(codes, start)[0, 0].cpu().numpy()  # (t n 2)
    return codes[0], tracks
