"""``amplify-wm train video``, ``amplify-wm generate`` and ``amplify-wm eval video``.

Shape legend: b - clips, f - generated frames, h w - model frame size, H W - stored frame size,
q - motion codes, t - track steps, n - points.

- train: the video model on the frozen tokenizer's codes of the true tracks (AMPLIFY), or on
  text alone (``model.use_motion false``: the AVDC baseline), through the one trainer.
- generate: the forward model plans motion codes from the first frame and the instruction, the
  video model renders the next frames; each further segment re-plans from the last generated
  frame (resized back to the forward model's input size).
- eval: on held-out episodes, with the same seeds (hence the same noise): copying the first frame
  (no model: what the given frame alone scores; every condition is also paired against it), text only (AVDC),
  text + the forward model's predicted codes (AMPLIFY), text + the true tracks' codes (the upper
  bound); PSNR / SSIM / LPIPS on the generated frames; a GIF grid of real and generated clips.
  With ``controls``, also text + the true codes of *another* clip (``shuffled_tokens``), and for
  every token condition its per-clip difference to the true-codes sample: a model that ignores its
  codes gives shuffled = true to the pixel.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import time
from pathlib import Path
from typing import Literal

import numpy as np
import torch

from amplify_wm.config import ConfigError, atomic_write_text, build_config, derive_field, to_dict
from amplify_wm.data import keys
from amplify_wm.data.dataset import DataConfig
from amplify_wm.models.encoders import TextEncoderConfig, resolve_text_config
from amplify_wm.errors import InputError
from amplify_wm.models.forward import CODES, TEXT_EMB
from amplify_wm.training.runs import resolve_device, train_stage
from amplify_wm.planning import load_rgb
from amplify_wm.models.tokenizer import load_tokenizer
from amplify_wm.pretrained import resolve_model_dir
from amplify_wm.pretrained import CheckpointError
from amplify_wm.training.trainer import TrainConfig, default_collate, seed_everything
from video_diffusion.data import make_clips, resize_uint8
from video_diffusion.adherence import AdherenceScores
from video_diffusion.metrics import METRICS, clip_scores, lpips_or_reason, summary
from video_diffusion.model import SAMPLERS, TEXT_MASK, TEXT_TOKENS, VIDEO, VideoDiffusion, VideoDiffusionConfig, \
    check_eta, frame_steps, to_uint8  # fmt: skip
from video_diffusion.pipeline import VideoPipeline, load_forward_for, load_video_model, text_batch  # noqa: F401
from video_diffusion.text import TextTokenCache

log = logging.getLogger(__name__)

# Paper Table "Video Prediction" (Bridge): AVDC vs AVDC + AMPLIFY (LPIPS: lower is better).
PAPER_BRIDGE = {"avdc": {"psnr": 15.93, "ssim": 0.56, "lpips": 0.16}, "amplify": {"psnr": 16.40, "ssim": 0.59, "lpips": 0.19}}


def _avdc_train() -> TrainConfig:
    """AVDC's optimisation: Adam 1e-4, no weight decay, gradient clipping 1.0, EMA 0.999."""
    return TrainConfig(lr=1e-4, weight_decay=0.0, clip_grad=1.0, ema=True, ema_decay=0.999, batch_size=16,
                       grad_accum=1)  # fmt: skip


def _to(batch: dict, device) -> dict:
    return {k: v.to(device) if isinstance(v, torch.Tensor) else v for k, v in batch.items()}


# ---------------------------------------------------------------------- training
@dataclasses.dataclass
class TrainVideoConfig:
    """``amplify-wm train video``: the motion-conditioned (or text-only) video diffusion model."""

    data: DataConfig = dataclasses.field(default_factory=DataConfig)
    tokenizer: str | None = "runs/tokenizer/tiny"  # the frozen tokenizer of the motion codes; null for text only
    # Token states of T5 where its weights are here (the paper's), else of the offline MiniLM; the
    # checkpoint records which (``text.name`` resolved), and RESULTS and the report name it.
    text: TextEncoderConfig = dataclasses.field(default_factory=lambda: TextEncoderConfig(name="auto"))
    # horizon comes from the data; text_dim, max_text_tokens from the text encoder; codebook_size,
    # code_length, code_dim and the tokenizer's path and fingerprint from the tokenizer (a
    # conflicting value set by hand is an error).
    model: VideoDiffusionConfig = dataclasses.field(default_factory=VideoDiffusionConfig)
    train: TrainConfig = dataclasses.field(default_factory=_avdc_train)
    cache_dir: str = "runs/cache"
    out_dir: str = "runs/video"


def resolve_model_config(cfg: TrainVideoConfig, text_dim: int, tokenizer) -> VideoDiffusionConfig:
    """The model config with everything the data, text encoder and tokenizer fix filled in (checked)."""
    m = cfg.model
    if cfg.data.sample_views != 1:
        raise ConfigError(f"the video model renders one camera: data needs one view per sample (views "
                          f"{cfg.data.views}: set data.view_samples true or name one view)")  # fmt: skip
    if m.use_motion and not cfg.tokenizer:
        raise ConfigError("model.use_motion is true: set tokenizer to the frozen motion tokenizer's folder "
                          "(or model.use_motion false for the text-only baseline)")  # fmt: skip
    if not m.use_motion and cfg.tokenizer:
        raise ConfigError("model.use_motion is false (text only): set tokenizer null, this model reads no codes")
    m = derive_field(m, "horizon", cfg.data.horizon, "model")
    m = derive_field(m, "text_dim", text_dim, "model")
    m = derive_field(m, "max_text_tokens", cfg.text.max_length, "model")
    if tokenizer is not None:
        tok, fp = tokenizer
        if tok.config.num_views != 1 or tok.config.horizon != cfg.data.horizon:
            raise CheckpointError(f"the tokenizer at {cfg.tokenizer} takes {tok.config.num_views} views x "
                                  f"{tok.config.horizon} steps; the data gives 1 x {cfg.data.horizon}")  # fmt: skip
        m = derive_field(m, "codebook_size", tok.codebook_size, "model")
        m = derive_field(m, "code_length", tok.config.codes, "model")
        m = derive_field(m, "code_dim", tok.config.hidden, "model")
        m = dataclasses.replace(m, tokenizer_path=str(resolve_model_dir(cfg.tokenizer)), tokenizer_fingerprint=fp)
    return m


def build_video_model(cfg: TrainVideoConfig):
    """Steps 1-2 of training (the precision benchmark builds its model the same way):
    (cfg with the text encoder and model config resolved, the seeded model, the text cache, the tokenizer or None)."""
    # 1. The frozen tokenizer and text encoder fix the conditioning's vocabulary and width.
    cfg = dataclasses.replace(cfg, text=resolve_text_config(cfg.text))  # auto -> t5 or minilm, as stored
    tokenizer = load_tokenizer(cfg.tokenizer) if cfg.model.use_motion and cfg.tokenizer else None
    text = TextTokenCache(cfg.text, cfg.cache_dir)
    model_cfg = resolve_model_config(cfg, text.dim, tokenizer)
    cfg = dataclasses.replace(cfg, model=model_cfg)
    # 2. The model (seeded) with the tokenizer's code vectors.
    seed_everything(cfg.train.seed)
    model = VideoDiffusion(model_cfg)
    tok = tokenizer[0] if tokenizer else None
    if tok is not None:
        model.set_code_table(tok.code_table())
    return cfg, model, text, tok


def train_video(cfg: TrainVideoConfig) -> dict:
    from accelerate import PartialState

    cfg, model, text, tok = build_video_model(cfg)
    model_cfg = cfg.model
    if tok is not None:
        tok.to(PartialState(cpu=not torch.cuda.is_available()).device)  # codes are encoded on the accelerator
    # 3. Clips of both splits through the one pipeline; then the generic trainer.
    train_set = make_clips(cfg.data, "train", model_cfg, text, cfg.cache_dir, tok)
    val_set = make_clips(cfg.data, "val", model_cfg, text, cfg.cache_dir, tok) if cfg.data.val_fraction else None
    n_params = sum(p.numel() for p in model.parameters())
    log.info("video model (%s): %.2fM parameters, %d training clips",
             "text + motion" if model_cfg.use_motion else "text only", n_params / 1e6, len(train_set))  # fmt: skip
    return train_stage(model, train_set, val_set, cfg, {"data": to_dict(cfg.data), "text": to_dict(cfg.text)})


# ---------------------------------------------------------------------- generation
@dataclasses.dataclass
class GenerateConfig:
    """``amplify-wm generate --image first.png --prompt "..." --out clip.mp4``: a motion-conditioned video."""

    checkpoint: str = "runs/video/tiny"  # the video model (run folder or model dir)
    forward: str | None = "runs/forward/experiments"  # plans the motion codes (ignored by a text-only model)
    image: str = ""  # the first frame: RGB PNG/JPEG at the training data's frame size
    prompt: str = ""
    out: str = "clip.gif"  # .gif, .mp4 (OpenCV mp4v: players only) or .webm (VP8: browsers too)
    segments: int = 1  # motion windows one after another; each re-plans from the last generated frame
    sampler: Literal["ddpm", "ddim"] = "ddim"
    steps: int | None = None  # denoising steps (default: 100 for DDPM, 10 for DDIM)
    eta: float = 0.0  # DDIM's stochasticity (0 = deterministic, 1 = the posterior's variance); DDIM only
    guidance: float = 1.0  # classifier-free guidance weight (1 = the conditional model, 0 = unconditional)
    temperature: float = 0.0  # of the forward model's plan (0 = greedy, the paper's)
    top_k: int | None = None
    seed: int = 0
    tracks: bool = False  # draw each segment's predicted tracks on its first frame, beside the video
    scale: int = 2  # pixel upscaling of the written frames
    fps: float = 4.0
    cache_dir: str = "runs/cache"
    device: str = "auto"

    def __post_init__(self):
        if self.segments < 1 or self.scale < 1:
            raise ValueError(f"segments and scale must be >= 1, got {self.segments} and {self.scale}")
        if self.sampler not in SAMPLERS:
            raise ValueError(f"sampler must be one of {SAMPLERS}, got {self.sampler!r}")
        if not self.guidance >= 0:
            raise ValueError(f"guidance must be >= 0, got {self.guidance}")
        check_eta(self.sampler, self.eta)


@torch.no_grad()
def generate(cfg: GenerateConfig) -> dict:
    from amplify_wm.tracks.viz import VIDEO_SUFFIXES, draw_tracks, write_video

    # 1. Check inputs before loading anything heavy.
    if not cfg.prompt.strip():
        raise InputError("--prompt is empty: the video model is conditioned on an instruction")
    if not cfg.image:
        raise InputError("--image is required (the first frame)")
    if Path(cfg.out).suffix.lower() not in VIDEO_SUFFIXES:
        raise InputError(f"--out {cfg.out}: the video is written as one of {VIDEO_SUFFIXES}")
    # 2. The pipeline: the video model, and for motion conditioning the forward model of the same tokenizer.
    pipe = VideoPipeline.from_pretrained(cfg.checkpoint, forward=cfg.forward, cache_dir=cfg.cache_dir,
                                         device=resolve_device(cfg.device))  # fmt: skip
    c = pipe.video.config
    image = load_rgb(cfg.image, pipe.frame_size)  # (H W 3) uint8: wrong size or channel layout -> InputError
    # 3. Plan, sample, go on from the last generated frame (one generator for plans and noise).
    out = pipe(image, cfg.prompt, cfg.steps, cfg.guidance, cfg.segments, torch.Generator().manual_seed(cfg.seed),
               cfg.sampler, cfg.eta, cfg.temperature, cfg.top_k)  # fmt: skip
    # 4. Compose (each segment's planned tracks on its first frame, beside the video) and write atomically.
    panels = []
    if cfg.tracks:
        for k, tracks in enumerate(out.tracks):  # segment k starts from frame k f (0: the given one)
            start = image if k == 0 else resize_uint8(out.frames[k * c.future_frames], pipe.frame_size)
            panels.append(draw_tracks(start, tracks, None, image_size=pipe.frame_size, scale=1))
        if not panels:
            log.warning("--tracks: %s is a text-only model; there are no motion plans to draw", cfg.checkpoint)
    h, w = c.image_size[0] * cfg.scale, c.image_size[1] * cfg.scale
    out_frames = []
    for i, f in enumerate(out.frames):
        row = [resize_uint8(f, (h, w)) if cfg.scale > 1 else f]
        if panels:
            segment = max(0, (i - 1) // c.future_frames)  # frame 0 and segment 0's frames show plan 0
            row.append(resize_uint8(panels[segment], (h, w)))
        out_frames.append(np.concatenate(row, axis=1))
    path = write_video(np.stack(out_frames), cfg.out, fps=cfg.fps)
    return {"out": str(path), "frames": len(out_frames), "size": list(out_frames[0].shape[:2]), "prompt": cfg.prompt,
            "segments": cfg.segments, "codes": [p.tolist() for p in out.plans], "sampler": cfg.sampler, "eta": cfg.eta,
            "guidance": cfg.guidance}  # fmt: skip


# ---------------------------------------------------------------------- evaluation
CONDITIONS = ("text_only", "predicted_tokens", "true_tokens", "shuffled_tokens")
TOKEN_CONDITIONS = ("predicted_tokens", "true_tokens", "shuffled_tokens")  # the motion model's conditions


@dataclasses.dataclass
class EvalVideoConfig:
    """``amplify-wm eval video``: text only vs text + predicted vs text + true motion tokens, same seeds.

    ``controls``: also ``shuffled_tokens``, the motion model given the true codes of another evaluated
    clip. The donor of clip k (of the n evaluated, in order) is clip (k + n // 2) mod n: a derangement
    for any n >= 2, the same whatever ``batch_size``, and half the split away, so (episodes being
    ordered by task) mostly another task's motion rather than the same episode's other camera. With a
    single clip there is no other clip: the condition is skipped with a warning, said in the result.
    """

    checkpoint: str = "runs/video/tiny"  # the motion-conditioned video model (or a text-only one, scored alone)
    baseline: str | None = "runs/video/tiny_text"  # the text-only model (AVDC); null = skip that row
    forward: str = "runs/forward/experiments"  # plans the predicted tokens (same tokenizer as checkpoint)
    data: DataConfig | None = None  # default: the data the video model was trained on
    split: str = "val"
    clip_starts: list[int] = dataclasses.field(default_factory=lambda: [0])  # window start frames per episode
    max_clips: int | None = None  # spread evenly over the split's clips (null = all)
    seeds: int = 1  # samples per clip and condition; seed s gives every condition the same noise
    seed: int = 0
    sampler: Literal["ddpm", "ddim"] = "ddim"
    steps: int | None = None
    eta: float = 0.0  # DDIM's stochasticity (0 = deterministic); DDIM only
    guidance: float = 1.0
    temperature: float = 0.0  # of the forward model's plans (0 = greedy)
    batch_size: int = 8
    controls: bool = False  # add shuffled_tokens and the per-clip differences to true_tokens (see above)
    # Whole episodes instead of clips: each held-out episode generated by chained segments from its
    # first frame and scored against the real episode (video_diffusion/episodes.py; clip_starts unused).
    episodes: bool = False
    # Motion adherence of every row (video_diffusion/adherence.py): window clips, the true tracks' data.
    adherence: bool = True
    gif: bool = True
    gif_tasks: int = 4  # rows of the GIF grid: one held-out clip of each of this many tasks
    gif_scale: int = 3
    lpips_weights: str | None = None  # AlexNet file; default the torch hub cache
    cache_dir: str = "runs/cache"
    out: str | None = None  # default: <run>/eval_video_<split>.json
    device: str = "auto"

    def __post_init__(self):
        if self.seeds < 1 or self.batch_size < 1:
            raise ValueError(f"seeds and batch_size must be >= 1, got {self.seeds} and {self.batch_size}")
        if not self.clip_starts or min(self.clip_starts) < 0:
            raise ValueError(f"clip_starts must be non-negative start frames, got {self.clip_starts}")
        if self.max_clips is not None and self.max_clips < 1:
            raise ValueError(f"max_clips must be >= 1 or null, got {self.max_clips}")
        check_eta(self.sampler, self.eta)


def _eval_models(cfg: EvalVideoConfig):
    """The three models (and the tokenizer) the evaluation compares, checked to belong together.

    A text-only ``--checkpoint`` with ``--baseline null`` is AVDC alone: the rows are copying the
    first frame and text only, with no forward model or tokenizer (returned as ``None``).
    """
    model, meta, model_dir = load_video_model(cfg.checkpoint)
    if not model.config.use_motion:
        if cfg.baseline:
            raise CheckpointError(f"{model_dir} is a text-only model; --checkpoint must be the motion-conditioned "
                                  "one (pass the text-only model as --baseline), or pass --baseline null to "
                                  "score the text-only model alone")  # fmt: skip
        if cfg.controls:
            raise InputError(f"--controls true needs a motion-conditioned --checkpoint; {model_dir} is text only")
        return None, meta, model_dir, None, None, None, model
    forward, fmeta = load_forward_for(model, cfg.forward)
    tokenizer, _ = load_tokenizer(model.config.tokenizer_path, model.config.tokenizer_fingerprint)
    baseline = None
    if cfg.baseline:
        baseline, bmeta, bdir = load_video_model(cfg.baseline)
        if baseline.config.use_motion:
            raise CheckpointError(f"the baseline {bdir} reads motion codes; it must be a text-only model")
        for name in ("image_size", "future_frames", "horizon"):
            if getattr(baseline.config, name) != getattr(model.config, name):
                raise CheckpointError(f"the baseline {bdir} has {name} {getattr(baseline.config, name)}, "
                                      f"{model_dir} has {getattr(model.config, name)}")  # fmt: skip
        if bmeta["text"] != meta["text"]:
            raise CheckpointError(f"the baseline {bdir} uses another text encoder than {model_dir}")
    return model, meta, model_dir, forward, fmeta, tokenizer, baseline


ADHERENCE_ABOUT = ("each clip (first frame + generated frames) tracked with OpenCV DIS flow from the 20 x 20 grid at "
                   "the tracks' frame size, scored (delta_auc, pixel_accuracy, first step left out) on the points the "
                   "real clip moves: vs_true against its true tracks, vs_real against the real clip tracked alike, "
                   "vs_codes against the tracks its conditioning codes decode to; real = the real clip tracked alike "
                   "(the tracker's ceiling), copy_first_frame = zero motion; n = clips with moving points")  # fmt: skip


def _pipelines(model, baseline, text, frame_size, forward, forward_text, tokenizer, cache_dir) -> dict:
    """condition -> the pipeline that renders it (the text-only model alone, the motion model for the token rows)."""
    pipes = {}
    if baseline is not None:
        pipes["text_only"] = VideoPipeline(baseline, text, frame_size, cache_dir=cache_dir)
    if model is not None:
        motion = VideoPipeline(model, text, frame_size, forward, forward_text, tokenizer, cache_dir)
        pipes.update({k: motion for k in TOKEN_CONDITIONS})
    return pipes


def select_clips(clips, starts: list[int], max_clips: int | None) -> list[int]:
    """Sample indices whose window starts at one of ``starts`` (every camera), evenly thinned to ``max_clips``."""
    chosen = np.flatnonzero(np.isin(clips.windows.index[:, 2], starts))
    if not len(chosen):
        raise InputError(f"no held-out window starts at frames {starts}")
    if max_clips is not None and len(chosen) > max_clips:
        chosen = chosen[np.round(np.linspace(0, len(chosen) - 1, max_clips)).astype(int)]
    return chosen.tolist()


def shuffled_donors(n: int) -> np.ndarray:
    """(n) positions: evaluated clip k takes the true codes of clip (k + n // 2) mod n (no clip its own, n >= 2)."""
    if n < 2:
        raise ValueError(f"shuffled codes need at least 2 clips, got {n}")
    return (np.arange(n) + n // 2) % n


def _controls(clips, chosen: list[int]) -> tuple[dict, np.ndarray | None]:
    """The donor clip of each evaluated clip (None with a single clip: skipped, said) and how alike the codes are."""
    if len(chosen) < 2:
        skipped = f"shuffled_tokens needs at least 2 clips, {len(chosen)} evaluated"
        log.warning("eval video: controls are on, but %s: the condition is skipped", skipped)
        return {"skipped": skipped}, None
    donors = np.asarray(chosen)[shuffled_donors(len(chosen))]
    true_codes, donor_codes = clips.codes[chosen], clips.codes[donors]  # (n q)
    same_task = [clips.task(i) == clips.task(j) for i, j in zip(chosen, donors)]
    return {"shuffled_donor": "clip k of the n evaluated takes the true codes of clip (k + n // 2) mod n",
            "shuffled_token_agreement": float((donor_codes == true_codes).float().mean()),  # cf. predicted accuracy
            "shuffled_same_task_fraction": float(np.mean(same_task))}, donors  # fmt: skip


@torch.no_grad()
def eval_video(cfg: EvalVideoConfig) -> dict:
    start_time = time.perf_counter()
    # 1. Models and metrics.
    model, meta, model_dir, forward, fmeta, tokenizer, baseline = _eval_models(cfg)
    data = cfg.data or build_config(DataConfig, meta["data"])
    lpips_metric, lpips_reason = lpips_or_reason(cfg.lpips_weights)
    device = resolve_device(cfg.device)
    for m in (model, forward, tokenizer, baseline, lpips_metric):
        if m is not None:
            m.to(device)
    video_cfg = (model or baseline).config  # the sizes every evaluated model shares (checked above)
    # 2. Held-out clips through the training pipeline, with the forward model's inputs and the true codes.
    text = TextTokenCache(build_config(TextEncoderConfig, meta["text"]), cfg.cache_dir)
    forward_text = build_config(TextEncoderConfig, fmeta["text"]) if fmeta else None
    clips = make_clips(data, cfg.split, video_cfg, text, cfg.cache_dir, tokenizer, forward_text=forward_text,
                       with_images=True)  # fmt: skip
    chosen = select_clips(clips, [0] if cfg.episodes else cfg.clip_starts, cfg.max_clips)
    # 3. The controls' donors: clip k is given the true codes of clip donors[k] (another clip).
    controls, donors = _controls(clips, chosen) if cfg.controls else ({}, None)
    if cfg.episodes:
        return _eval_episodes(cfg, clips, chosen, donors, controls, model, model_dir, forward, baseline, video_cfg,
                              tuple(data.image_size), lpips_metric, device, start_time, meta["text"], text,
                              forward_text, tokenizer)  # fmt: skip
    # 4. Every batch of clips under every condition and seed, with the same noise per seed.
    frame_size = tuple(data.image_size)
    pipes = _pipelines(model, baseline, text, frame_size, forward, forward_text, tokenizer, cfg.cache_dir)
    active = [k for k in CONDITIONS if k in pipes and (k != "shuffled_tokens" or donors is not None)]
    scores = {k: {m: [] for m in METRICS} for k in active}
    pixel_diff = {k: [] for k in active if k in TOKEN_CONDITIONS and k != "true_tokens"}  # |sample - true-codes sample|
    with_true = "true_tokens" in active  # false for a text-only model scored alone
    true_error = []  # |true-codes sample - real frames|: the scale of pixel_diff
    # Copying the first frame (no model): what a clip's PSNR owes to the frame every condition is given.
    copy_scores, copy_tasks = {m: [] for m in METRICS}, []
    copy_paired = {"psnr": [], "ssim": []}  # per sample, aligned with scores[name] (repeated per seed)
    tasks, token_hits, gif_pick = [], 0.0, {}
    # Motion adherence (window clips: the true tracks cover their frames): every row, and the real clip.
    adh = AdherenceScores(frame_size) if cfg.adherence and video_cfg.clip == "window" else None
    for start in range(0, len(chosen), cfg.batch_size):
        idx = chosen[start : start + cfg.batch_size]
        batch = _to(default_collate([clips[i] for i in idx]), device)
        video = batch[VIDEO]  # (b 1+f 3 h w)
        text_keys = {TEXT_TOKENS: batch[TEXT_TOKENS], TEXT_MASK: batch[TEXT_MASK]}
        codes = {"text_only": None}
        if forward is not None:
            predicted = pipes["predicted_tokens"].plan(batch[keys.IMAGES][:, 0].cpu().numpy(), batch[TEXT_EMB],
                                                       cfg.temperature, generator=torch.Generator(device=device).manual_seed(cfg.seed))  # fmt: skip
            token_hits += float((predicted == batch[CODES]).float().mean(1).sum())
            codes.update(predicted_tokens=predicted, true_tokens=batch[CODES])
        if donors is not None:
            codes["shuffled_tokens"] = clips.codes[donors[start : start + len(idx)]].to(device)  # (b q)
        target = (video[:, 1:].float().cpu() + 1) / 2  # generated frames only
        first01 = (video[:, :1].float().cpu() + 1) / 2  # (b 1 3 h w)
        copied = first01.expand_as(target).contiguous()  # (b f 3 h w)
        copy = clip_scores(copied, target, lpips_metric)
        for k, v in copy.items():
            copy_scores[k] += v
        for k in copy_paired:
            copy_paired[k] += copy[k] * cfg.seeds
        copy_tasks += [clips.task(i) for i in idx]
        tasks += [clips.task(i) for i in idx] * cfg.seeds
        true_tracks = decoded = None
        if adh is not None:
            true_tracks = np.stack([clips.true_tracks(i) for i in idx])  # (b f n 2)
            steps = frame_steps(video_cfg.horizon, video_cfg.future_frames)
            decoded = {k: pipes["true_tokens"].decode_tracks(v)[:, steps] for k, v in codes.items() if v is not None}
            real_tracks = adh.add("real", torch.cat([first01, target], 1), true_tracks)  # the tracker's ceiling
            adh.add("copy_first_frame", torch.cat([first01, copied], 1), true_tracks, real_tracks)  # zero motion
        for s in range(cfg.seeds):
            preds = {}
            for name in active:
                given = codes[name]
                gen = torch.Generator().manual_seed((cfg.seed + s) * 1_000_003 + start)  # same noise for every condition
                segs, _ = pipes[name].rollout(video[:, 0], None, text_keys, None, 1,
                                              codes=None if given is None else (lambda k, live, c=given: c[live]),
                                              sampler=cfg.sampler, steps=cfg.steps, guidance=cfg.guidance, eta=cfg.eta,
                                              generator=gen)  # fmt: skip
                out = torch.stack([seg[0] for seg in segs]).cpu()  # (b f 3 h w) in [-1, 1]
                pred = preds[name] = (out + 1) / 2
                for m, v in clip_scores(pred, target, lpips_metric).items():
                    scores[name][m] += v
                if adh is not None:
                    adh.add(name, torch.cat([first01, pred], 1), true_tracks, real_tracks, decoded.get(name))
                if s == 0:
                    for j, i in enumerate(idx):
                        task = clips.task(i)
                        if task not in gif_pick or gif_pick[task][0] == i:
                            gif_pick.setdefault(task, (i, {}))[1][name] = to_uint8(out[j])
            for name in pixel_diff:  # same noise: only the codes differ
                pixel_diff[name] += _mean_abs(preds[name], preds["true_tokens"]).tolist()
            if with_true:
                true_error += _mean_abs(preds["true_tokens"], target).tolist()
        log.info("eval video: %d / %d clips", min(start + cfg.batch_size, len(chosen)), len(chosen))
    # 5. Means, per task, the gains over text only and the paired differences to the true codes.
    result = {"checkpoint": str(model_dir), "baseline": cfg.baseline, "split": cfg.split,
              "forward": cfg.forward if forward is not None else None,  # unused by a text-only model alone
              "clips": len(chosen), "seeds": cfg.seeds, "samples_per_condition": len(chosen) * cfg.seeds,
              "episodes": len(clips.windows.refs), "sampler": cfg.sampler,
              "steps": cfg.steps or (video_cfg.train_timesteps if cfg.sampler == "ddpm" else 10), "eta": cfg.eta,
              "guidance": cfg.guidance, "frames_scored_per_clip": video_cfg.future_frames,
              "image_size": list(video_cfg.image_size),
              "predicted_token_accuracy": token_hits / len(chosen) if forward is not None else None,
              "text_encoder": meta["text"],
              "lpips_available": lpips_metric is not None, "lower_is_better": ["lpips"], "best_at_one": ["sharpness"]}  # fmt: skip
    if lpips_reason:
        result["lpips_unavailable"] = lpips_reason
    result["copy_first_frame"] = summary(copy_scores)  # deterministic: one score per clip (n = clips)
    result["copy_first_frame"]["per_task"] = {t: summary({k: [v for v, tt in zip(vals, copy_tasks) if tt == t]
                                                          for k, vals in copy_scores.items()}) for t in sorted(set(copy_tasks))}  # fmt: skip
    for name in active:
        result[name] = summary(scores[name])
        # Paired with the copy of the same clip's first frame: what the model adds to it.
        result[f"{name}_minus_copy_first_frame"] = summary({k: (np.asarray(scores[name][k]) - np.asarray(copy_paired[k])).tolist()
                                                             for k in ("psnr", "ssim")})  # fmt: skip
        result[name]["per_task"] = {t: summary({k: [v for v, tt in zip(vals, tasks) if tt == t] for k, vals in
                                                 scores[name].items()}) for t in sorted(set(tasks))}  # fmt: skip
    for name in active:  # per sample (batch, seed, clip), so runs on the same clips pair up
        result[name].update(psnr_per_sample=scores[name]["psnr"], ssim_per_sample=scores[name]["ssim"])
    for name in [k for k in TOKEN_CONDITIONS if k in active and "text_only" in active]:
        # Paired by sample: the same clip and noise under both models.
        result[f"{name}_minus_text_only"] = summary({k: (np.asarray(scores[name][k]) - np.asarray(scores["text_only"][k])).tolist()
                                                     for k in ("psnr", "ssim")})  # fmt: skip
    if with_true:
        result["vs_true_tokens"] = _vs_true_tokens(scores, pixel_diff, true_error)
    if adh is not None:
        result["adherence"] = {"about": ADHERENCE_ABOUT, **adh.result()}
    if cfg.controls:
        result["controls"] = controls
    result["paper_bridge"] = PAPER_BRIDGE
    out = Path(cfg.out) if cfg.out else model_dir.parent / f"eval_video_{cfg.split}.json"
    if cfg.gif:
        result["gif"] = str(_grid_gif(clips, gif_pick, active, out.with_suffix(".gif"), cfg.gif_tasks, cfg.gif_scale))
    result["wall_s"] = round(time.perf_counter() - start_time, 1)
    atomic_write_text(out, json.dumps(result, indent=2))
    result["out"] = str(out)
    return result


def _eval_episodes(cfg, clips, chosen, donors, controls, model, model_dir, forward, baseline, video_cfg, frame_size,
                   lpips_metric, device, start_time, text_encoder: dict, text, forward_text, tokenizer) -> dict:  # fmt: skip
    """``eval video --episodes true``: whole held-out episodes by chained segments (video_diffusion/episodes.py)."""
    from amplify_wm.tracks.viz import write_video
    from video_diffusion.episodes import chain_episodes, episode_result

    pipes = _pipelines(model, baseline, text, frame_size, forward, forward_text, tokenizer, cfg.cache_dir)
    if donors is None:
        pipes.pop("shuffled_tokens", None)
    donor_of = {} if donors is None else {int(i): int(d) for i, d in zip(chosen, donors)}
    chained = chain_episodes(clips, chosen, pipes, cfg, device, donor_of, lpips_metric)
    result = {"checkpoint": str(model_dir), "baseline": cfg.baseline, "split": cfg.split,
              "forward": cfg.forward if forward is not None else None,  # unused by a text-only model alone
              "mode": "episodes", "clip": video_cfg.clip, "sampler": cfg.sampler,
              "steps": cfg.steps or (video_cfg.train_timesteps if cfg.sampler == "ddpm" else 10), "eta": cfg.eta,
              "guidance": cfg.guidance, "image_size": list(video_cfg.image_size), "text_encoder": text_encoder,
              "lpips_available": lpips_metric is not None, "lower_is_better": ["lpips"], "best_at_one": ["sharpness"],
              **episode_result(chained, chosen, cfg, start_time)}  # fmt: skip
    if cfg.controls:
        result["controls"] = controls
    result["paper_bridge"] = PAPER_BRIDGE
    out = Path(cfg.out) if cfg.out else model_dir.parent / f"eval_video_episodes_{cfg.split}.json"
    if cfg.gif:  # real | each condition, over the first evaluated episode
        import cv2

        columns = ["real"] + [c for c in chained["active"]]
        panels = [chained["gif"][c] for c in columns]
        grid = np.ascontiguousarray(np.concatenate([np.repeat(np.repeat(p, cfg.gif_scale, 1), cfg.gif_scale, 2)
                                                    for p in panels], axis=2))  # fmt: skip
        width = grid.shape[2] // len(columns)
        for frame in grid:
            for j, name in enumerate(columns):
                cv2.putText(frame, name.replace("_tokens", "").replace("_first_frame", ""), (j * width + 2, 10),
                            cv2.FONT_HERSHEY_SIMPLEX, 0.3, (255, 255, 255), 1)  # fmt: skip
        result["gif"] = str(write_video(grid, out.with_suffix(".gif"), fps=4.0))
    atomic_write_text(out, json.dumps(result, indent=2))
    result["out"] = str(out)
    return result


def _mean_abs(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(b f 3 h w) x2 in [0, 1] -> (b) mean absolute pixel difference per clip."""
    return (a.double() - b.double()).abs().mean(dim=(1, 2, 3, 4))


def _vs_true_tokens(scores: dict, pixel_diff: dict[str, list[float]], true_error: list[float]) -> dict:
    """Per token condition, the mean per-sample (condition - true_tokens) PSNR / SSIM and |sample - true sample|.

    Samples are paired (same clip, same noise), so the s.e.m. is that of the paired differences.
    ``true_tokens_error`` (|true-codes sample - real frames|) is the scale a pixel difference is read against.
    """
    true = scores["true_tokens"]
    out = {}
    for name, diffs in pixel_diff.items():
        paired = {k: (np.asarray(scores[name][k]) - np.asarray(true[k])).tolist() for k in ("psnr", "ssim")}
        out[name] = summary({**paired, "pixel_abs_diff": diffs})
    out["true_tokens_error"] = summary({"pixel_abs_diff": true_error})
    return out


def _grid_gif(clips, picks: dict, conditions: list[str], path: Path, max_tasks: int, scale: int) -> Path:
    """Rows: one held-out clip per task; columns: real, then each condition; frames play over time."""
    import cv2

    from amplify_wm.tracks.viz import write_video

    labels = {"text_only": "text", "predicted_tokens": "+pred", "true_tokens": "+true", "shuffled_tokens": "+shuf"}
    rows = []
    for task in sorted(picks)[:max_tasks]:
        i, generated = picks[task]
        real = to_uint8(clips[i][VIDEO])  # (1+f h w 3)
        columns = [real] + [np.concatenate([real[:1], generated[name]]) for name in conditions]
        rows.append(np.concatenate([np.repeat(np.repeat(c, scale, 1), scale, 2) for c in columns], axis=2))
    grid = np.ascontiguousarray(np.concatenate(rows, axis=1))  # (1+f H' W' 3)
    panel_w = grid.shape[2] // (1 + len(conditions))
    for frame in grid:
        for j, name in enumerate(["real"] + [labels[c] for c in conditions]):
            cv2.putText(frame, name, (j * panel_w + 2, 10), cv2.FONT_HERSHEY_SIMPLEX, 0.3, (255, 255, 255), 1)
    return write_video(grid, path, fps=2.0)
