"""``amplify-wm train tokenizer`` and ``amplify-wm eval tokenizer``.

Shape legend: b - batch, v - views, t - track frames, n - points, l - codes.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
from pathlib import Path

import numpy as np
import torch

from amplify_wm.config import atomic_write_text, build_config, to_dict
from amplify_wm.data import keys
from amplify_wm.data.dataset import DataConfig, WindowDataset
from amplify_wm.errors import InputError
from amplify_wm.metrics import TrackScores
from amplify_wm.models.tokenizer import MotionTokenizer, TokenizerConfig, load_tokenizer
from amplify_wm.pretrained import CheckpointError, read_model_config, resolve_model_dir
from amplify_wm.tracks.classes import Decoding
from amplify_wm.tracks.viz import tracks_gif
from amplify_wm.training.runs import resolve_device, train_stage
from amplify_wm.training.trainer import TrainConfig, default_collate, seed_everything

log = logging.getLogger(__name__)


def data_model_mismatches(data: DataConfig, model: TokenizerConfig) -> list[str]:
    """How the data windows differ from the layout the tokenizer is built for (empty if they fit)."""
    problems = []
    if data.sample_views != model.num_views:
        per = " per sample (view_samples)" if data.view_samples else ""
        problems.append(
            f"data.views {data.views} has {data.sample_views} views{per}, model.num_views is {model.num_views}"
        )
    elif model.views is not None and not data.view_samples and list(data.views) != list(model.views):
        problems.append(f"data.views {list(data.views)} are not the model's views {list(model.views)} (in order)")
    if data.horizon != model.horizon:
        problems.append(f"data.horizon {data.horizon} != model.horizon {model.horizon}")
    if tuple(data.image_size) != tuple(model.image_size):
        problems.append(f"data.image_size {tuple(data.image_size)} != model.image_size {tuple(model.image_size)}")
    return problems


def check_data_fits_model(data: DataConfig, model: TokenizerConfig, where: str) -> None:
    problems = data_model_mismatches(data, model)
    if problems:
        raise CheckpointError(f"{where}: the data does not match the tokenizer: " + "; ".join(problems))


@dataclasses.dataclass
class TrainTokenizerConfig:
    """``amplify-wm train tokenizer``: fit the FSQ motion tokenizer on track windows."""

    data: DataConfig = dataclasses.field(default_factory=DataConfig)
    model: TokenizerConfig = dataclasses.field(default_factory=TokenizerConfig)
    train: TrainConfig = dataclasses.field(default_factory=TrainConfig)
    out_dir: str = "runs/tokenizer"

    def __post_init__(self):
        if data_model_mismatches(self.data, self.model):
            raise ValueError(
                "model.views / model.num_views / model.horizon / model.image_size must match data.views / "
                f"data.horizon / data.image_size: {'; '.join(data_model_mismatches(self.data, self.model))}; set both"
            )


def with_view_names(cfg: TrainTokenizerConfig) -> TrainTokenizerConfig:
    """``model.views`` = the data's camera names, in data order, unless set (then they must agree)."""
    if cfg.model.views is not None or cfg.data.view_samples:  # one camera per sample: no names to weigh
        return cfg
    return dataclasses.replace(cfg, model=dataclasses.replace(cfg.model, views=list(cfg.data.views)))


def _fields(model: TokenizerConfig) -> tuple[str, ...]:
    return (keys.TRACKS, keys.IMAGES) if model.image_conditioned else (keys.TRACKS,)


def train_tokenizer(cfg: TrainTokenizerConfig) -> dict:
    cfg = with_view_names(cfg)  # the loss weights follow camera names (paper: agentview 0.9, eye_in_hand 0.1)
    # 1. Data: episodes split into train / validation; windows read lazily from the track files.
    train_set = WindowDataset(cfg.data, "train", fields=_fields(cfg.model))
    val_set = WindowDataset(cfg.data, "val", fields=_fields(cfg.model)) if cfg.data.val_fraction > 0 else None
    log.info(
        "tokenizer: %d train windows (%d episodes), %s val windows",
        len(train_set),
        len(train_set.refs),
        len(val_set) if val_set else 0,
    )
    # 2. Model, seeded before its weights are drawn.
    seed_everything(cfg.train.seed)
    model = MotionTokenizer(cfg.model)
    n_params = sum(p.numel() for p in model.parameters())
    log.info(
        "tokenizer: %.2fM parameters (paper: 31M); view loss weights %s",
        n_params / 1e6,
        dict(
            zip(
                cfg.model.views or [f"view {i}" for i in range(cfg.model.num_views)],
                (round(w, 4) for w in cfg.model.weights),
            )
        ),
    )
    # 3. Train.
    return train_stage(model, train_set, val_set, cfg, {"data": to_dict(cfg.data)})


@dataclasses.dataclass
class EvalTokenizerConfig:
    """``amplify-wm eval tokenizer``: reconstruction metrics, codebook usage and a GIF."""

    checkpoint: str = "runs/tokenizer/model"  # a model directory, a run folder, or a checkpoints/step_N folder
    data: DataConfig | None = None  # default: the data config the tokenizer was trained with
    split: str = "val"  # val | train | all
    batch_size: int = 64
    max_batches: int | None = None  # None = the whole split
    out: str | None = None  # metrics JSON (default: <run>/eval_tokenizer.json)
    # How the classes become tracks (argmax | expected | expected_moving); null = the tokenizer's
    # own. When it is not argmax, the argmax reconstruction (the paper's) is scored beside it as
    # "reconstruction_argmax".
    decode: Decoding | None = None
    gif: bool = True  # write a GIF of true vs reconstructed tracks next to `out`
    device: str = "auto"  # auto | cpu | cuda

    def __post_init__(self):
        if self.split not in ("val", "train", "all"):
            raise ValueError(f"split must be val, train or all, got {self.split!r}")
        if self.batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {self.batch_size}")


def codebook_stats(counts: np.ndarray) -> dict[str, float]:
    """Usage (share of codes ever used) and perplexity (exp of the code entropy) from counts."""
    total = counts.sum()
    p = counts[counts > 0] / total
    return {
        "codes_used": int((counts > 0).sum()),
        "codebook_size": int(len(counts)),
        "codebook_usage": float((counts > 0).mean()),
        "perplexity": float(math.exp(-(p * np.log(p)).sum())),
    }


@torch.no_grad()
def eval_tokenizer(cfg: EvalTokenizerConfig) -> dict:
    # 1. The model and the data it was trained with (or the data asked for, if it fits).
    model, _ = load_tokenizer(cfg.checkpoint)
    model.use_decoding(cfg.decode)
    model_dir = resolve_model_dir(cfg.checkpoint)
    meta = read_model_config(model_dir)
    if cfg.data is not None:
        data_cfg = cfg.data
    elif "data" in meta:
        data_cfg = build_config(DataConfig, meta["data"])
    else:
        raise CheckpointError(f"{model_dir}/config.json records no data config; pass --data.* settings")
    check_data_fits_model(data_cfg, model.config, str(model_dir))
    device = resolve_device(cfg.device)
    model.to(device).eval()
    dataset = WindowDataset(data_cfg, cfg.split, fields=(*_fields(model.config), keys.VIS))
    loader = torch.utils.data.DataLoader(
        dataset, batch_size=cfg.batch_size, shuffle=False, collate_fn=default_collate, num_workers=0
    )
    # 2. Reconstruct every window; scores over all and moving points, overall and per task.
    scores = TrackScores(tuple(model.config.image_size))
    counts = np.zeros(model.codebook_size, dtype=np.int64)
    for i, batch in enumerate(loader):
        if cfg.max_batches is not None and i >= cfg.max_batches:
            break
        tracks = batch[keys.TRACKS].to(device)  # (b v t n 2)
        images = batch.get(keys.IMAGES)
        images = images.to(device) if images is not None else None
        # The config's decoding, and the paper's argmax beside it when that differs; (b v t n 2), (b l).
        beside = model.config.decode != "argmax"
        recon, indices = model.reconstruct_each(tracks, images, (None, "argmax") if beside else (None,))
        preds = {"reconstruction": recon[None], "zero_motion": tracks[:, :, :1].expand_as(tracks)}  # zero: points stay
        if beside:
            preds["reconstruction_argmax"] = recon["argmax"]
        first = i * cfg.batch_size  # the loader keeps dataset order
        scores.add(tracks, preds, [dataset.task(j) for j in range(first, first + len(tracks))])
        counts += np.bincount(indices.flatten().cpu().numpy(), minlength=model.codebook_size)
    if not scores.windows:
        raise InputError(f"split {cfg.split!r} gave no windows to evaluate")
    result = {
        "checkpoint": str(model_dir),
        "split": cfg.split,
        "episodes": len(dataset.refs),
        "decode": model.config.decode,
        # reconstruction / zero_motion over all points; the same on the points that move
        # (> 1 px at some step) under moving_points; and both per task.
        **scores.result(),
        "codebook": codebook_stats(counts),
        "parameters": sum(p.numel() for p in model.parameters()),
        "paper_libero_delta_auc_h16": 0.919,  # paper Table "Motion Tokenizer Ablations", causal mask
    }
    # 3. Write the metrics and a GIF of one held-out episode.
    out = Path(cfg.out) if cfg.out else model_dir.parent / f"eval_tokenizer_{cfg.split}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    if cfg.gif:
        result["gif"] = str(reconstruction_gif(model, dataset, str(out.with_suffix(".gif")), device))
    atomic_write_text(out, json.dumps(result, indent=2))
    result["out"] = str(out)
    return result


def reconstruction_gif(model: MotionTokenizer, dataset: WindowDataset, path: str, device, max_tasks: int = 4) -> Path:
    """True vs reconstructed tracks over every frame of one held-out episode of each of ``max_tasks`` tasks."""

    def reconstruct(idx: list[int]) -> dict[str, np.ndarray]:
        batch = default_collate([dataset[i] for i in idx])
        images = batch[keys.IMAGES].to(device) if keys.IMAGES in batch else None
        return {"tokenizer": model.reconstruct(batch[keys.TRACKS].to(device), images)[:, 0].cpu().numpy()}

    return tracks_gif(dataset, reconstruct, path, max_tasks)
