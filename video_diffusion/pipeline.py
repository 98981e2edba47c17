"""The video branch in memory, diffusers-style: plan motion, sample, go on from the last frame.

Shape legend: b - clips, f - generated frames per segment, h w - the video model's frame size,
H W - the data's frame size (the forward model's input), q - motion codes, t - track steps,
n - points.

    from video_diffusion import VideoPipeline

    pipe = VideoPipeline.from_pretrained("runs/main/video/motion", forward="runs/main/forward")
    out = pipe(first_frame, "open the door", segments=2, generator=torch.Generator().manual_seed(0))
    out.frames  # (1 + 2 f, h, w, 3) uint8: the given frame at the model's size, then the generated ones
    out.plans   # per segment, the (q) motion codes the forward model planned

``rollout`` is the one loop that ``amplify-wm generate``, ``eval video`` (clips and whole
episodes), the main job and ``examples/`` run: for each segment,

1. plan: the forward model predicts the codes from the segment's first frame (or the caller gives
   the codes: the true ones, another episode's);
2. sample: the video model renders ``future_frames`` frames from that frame, the instruction and
   the codes (with ``geometry: warp``, also the tracks the codes decode to, ``plan_tracks``);
3. go on: the last generated frame starts the next segment. The video model gets it in float at
   its own size; the forward model gets it as the uint8 frame of the data's size it was trained on.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from amplify_wm.config import build_config
from amplify_wm.data import keys
from amplify_wm.data.dataset import DataConfig
from amplify_wm.data.inputs import text_embeddings
from amplify_wm.errors import InputError
from amplify_wm.models.encoders import TextEncoderConfig
from amplify_wm.models.forward import CODES, TEXT_EMB, ForwardModel
from amplify_wm.models.tokenizer import load_tokenizer
from amplify_wm.pretrained import CheckpointError, read_model_config, resolve_model_dir
from video_diffusion.data import decode_codes, pad_tokens, plan_tracks, resize_uint8
from video_diffusion.model import (
    PLAN_TRACKS,
    TEXT_MASK,
    TEXT_TOKENS,
    VideoDiffusion,
    check_eta,
    prepare_frames,
    to_uint8,
)
from video_diffusion.text import TextTokenCache

Generators = torch.Generator | Callable[[int], torch.Generator] | None  # one for every segment, or one per segment
Codes = Callable[[int, list[int]], torch.Tensor] | None  # (segment, live clips) -> (b' q) codes; None: plan them


def load_video_model(path: str) -> tuple[VideoDiffusion, dict, Path]:
    """A video model from a run folder or model dir; another model type is a ``CheckpointError``."""
    model_dir = resolve_model_dir(path)
    model = VideoDiffusion.from_pretrained(model_dir)  # another model type: a CheckpointError from the loader
    meta = read_model_config(model_dir)
    for key in ("data", "text"):
        if key not in meta:
            raise CheckpointError(f"{model_dir}/config.json has no {key!r}: not written by `amplify-wm train video`")
    return model, meta, model_dir


def load_forward_for(video: VideoDiffusion, path: str) -> tuple[ForwardModel, dict]:
    """The forward model that plans codes for ``video``: it must predict the same tokenizer's codes."""
    model_dir = resolve_model_dir(path)
    forward = ForwardModel.from_pretrained(model_dir)  # another model type: a CheckpointError from the loader
    meta = read_model_config(model_dir)
    want, got = video.config.tokenizer_fingerprint, forward.config.tokenizer_fingerprint
    if want != got:
        raise CheckpointError(
            f"the forward model {model_dir} predicts the codes of tokenizer {got} "
            f"({forward.config.tokenizer_path}), the video model was trained on tokenizer {want} "
            f"({video.config.tokenizer_path}): the codes would mean something else"
        )
    if forward.config.cond.num_views != 1:
        raise CheckpointError(
            f"{model_dir} takes {forward.config.cond.num_views} views; the video model plans from one"
        )
    return forward, meta


def text_batch(states: torch.Tensor, max_tokens: int, b: int = 1) -> dict[str, torch.Tensor]:
    """(l e) token states of one instruction -> the video model's text keys for ``b`` clips."""
    tokens, mask = pad_tokens(states, max_tokens)
    return {TEXT_TOKENS: tokens[None].expand(b, -1, -1), TEXT_MASK: mask[None].expand(b, -1)}


def _generator(generators: Generators, k: int) -> torch.Generator | None:
    return generators(k) if callable(generators) else generators


@dataclasses.dataclass
class VideoPipelineOutput:
    """What one call returns, in memory."""

    frames: np.ndarray  # (1 + segments f, h, w, 3) uint8: the given first frame at the model's size, then generated
    plans: list[torch.Tensor]  # per segment, the (q) int64 codes that conditioned it (empty: a text-only model)
    tracks: list[np.ndarray]  # per segment, the (t n 2) normalised (row, col) tracks its codes decode to


class VideoPipeline:
    """A video model with the forward model that plans its codes and the tokenizer that decodes them.

    A text-only video model needs neither. ``frame_size`` is the data's frame size: the first frame
    a caller gives must have it (the forward model was trained on it); the video model resizes it
    to its own ``image_size`` with the training clips' preprocessing (``prepare_frames``).
    """

    def __init__(
        self,
        video: VideoDiffusion,
        text: TextTokenCache,
        frame_size: tuple[int, int],
        forward: ForwardModel | None = None,
        forward_text: TextEncoderConfig | None = None,
        tokenizer=None,
        cache_dir: str = "runs/cache",
    ):
        if video.config.use_motion and (forward is None or forward_text is None or tokenizer is None):
            raise InputError(
                "this video model is conditioned on motion codes: it needs its forward model (which "
                "plans them) and its tokenizer (which decodes them); pass forward=... and tokenizer=..."
            )
        self.video, self.text, self.frame_size = video, text, tuple(frame_size)
        self.forward, self.forward_text, self.tokenizer, self.cache_dir = forward, forward_text, tokenizer, cache_dir

    @classmethod
    def from_pretrained(
        cls,
        video: str,
        forward: str | None = None,
        tokenizer: str | None = None,
        cache_dir: str = "runs/cache",
        device: str | torch.device = "cpu",
    ) -> VideoPipeline:
        """Load a trained video model (run folder or model dir), and for a motion model its forward model.

        ``tokenizer`` defaults to the one the video model was trained on (its recorded path); either
        way it is checked against the video model's tokenizer fingerprint.
        """
        model, meta, model_dir = load_video_model(video)
        c = model.config
        frame_size = tuple(build_config(DataConfig, meta["data"]).image_size)
        text = TextTokenCache(build_config(TextEncoderConfig, meta["text"]), cache_dir)
        fwd = ftext = tok = None
        if c.use_motion:
            if not forward:
                raise InputError(
                    f"{model_dir} is conditioned on motion codes: pass forward= (the forward model that "
                    "plans them, trained on the same tokenizer)"
                )
            fwd, fmeta = load_forward_for(model, forward)
            if tuple(fwd.config.cond.image_size) != frame_size:
                raise CheckpointError(
                    f"the forward model takes {fwd.config.cond.image_size} frames, the video model "
                    f"was trained on {frame_size} frames"
                )
            ftext = build_config(TextEncoderConfig, fmeta["text"])
            tok, _ = load_tokenizer(tokenizer or c.tokenizer_path, c.tokenizer_fingerprint)
        return cls(model, text, frame_size, fwd, ftext, tok, cache_dir).to(device)

    def to(self, device: str | torch.device) -> VideoPipeline:
        for m in (self.video, self.forward, self.tokenizer):
            if m is not None:
                m.to(device)
        return self

    @property
    def device(self) -> torch.device:
        return next(self.video.parameters()).device

    # ------------------------------------------------------------------ conditioning
    def encode_prompt(self, prompt: str, b: int = 1) -> tuple[dict[str, torch.Tensor], torch.Tensor | None]:
        """The video model's text keys for ``b`` clips, and the forward model's (b e) embedding (None: text only)."""
        if not isinstance(prompt, str) or not prompt.strip():
            raise InputError("the prompt is empty: the video model is conditioned on an instruction")
        text = {
            k: v.to(self.device)
            for k, v in text_batch(self.text.get([prompt])[prompt], self.video.config.max_text_tokens, b).items()
        }
        emb = None
        if self.forward is not None:
            emb = (
                text_embeddings(self.forward_text, [prompt], self.cache_dir)[prompt][None].expand(b, -1).to(self.device)
            )
        return text, emb

    def plan(
        self,
        frames: np.ndarray,
        text_emb: torch.Tensor,
        temperature: float = 0.0,
        top_k: int | None = None,
        generator: torch.Generator | None = None,
    ) -> torch.Tensor:
        """(b H W 3) uint8 frames + (b e) instruction embeddings -> (b q) the forward model's codes."""
        images = torch.from_numpy(np.ascontiguousarray(frames))[:, None].to(self.device)  # (b 1 H W 3)
        return self.forward.generate(
            {keys.IMAGES: images, TEXT_EMB: text_emb}, temperature=temperature, top_k=top_k, generator=generator
        )

    def decode_tracks(self, codes: torch.Tensor) -> np.ndarray:
        """(b q) codes -> (b t n 2) normalised tracks from the 20 x 20 grid (the tokenizer's decoding)."""
        return decode_codes(self.tokenizer, codes).cpu().numpy()

    # ------------------------------------------------------------------ the loop
    @torch.no_grad()
    def rollout(
        self,
        first: torch.Tensor,
        plan_frames: np.ndarray | None,
        text: dict,
        text_emb: torch.Tensor | None,
        segments: int | list[int] = 1,
        codes: Codes = None,
        sampler: str = "ddim",
        steps: int | None = None,
        guidance: float = 1.0,
        eta: float = 0.0,
        generator: Generators = None,
        plan_generator: Generators = None,
        temperature: float = 0.0,
        top_k: int | None = None,
    ) -> tuple[list[list[torch.Tensor]], list[dict]]:
        """Chained segments for a batch of clips; the loop every caller shares.

        ``first``: (b 3 h w) first frames in [-1, 1] at the model's size; ``plan_frames``: the same
        frames as (b H W 3) uint8 at the data's size, for the forward model (None: text only, or
        ``codes`` given). ``segments``: for every clip, or one count per clip (a clip stops after
        its own). ``codes(k, live)``: the codes of segment k for the clips ``live`` still running;
        None plans them with the forward model. ``generator``: the sampling noise, one generator or
        one per segment (``k -> generator``); ``plan_generator`` likewise for the plans (default:
        the sampling one).

        Returns per clip its list of (f 3 h w) segments in [-1, 1], and per segment
        ``{"live": clip indices, "codes": (b' q) or None}``.
        """
        # 1. Check inputs.
        video, b = self.video, first.shape[0]
        counts = self._segment_counts(first, plan_frames, text_emb, segments, codes, sampler, eta)
        current = first
        frames = None if plan_frames is None else [np.asarray(f) for f in plan_frames]  # (H W 3) uint8 per clip
        out: list[list[torch.Tensor]] = [[] for _ in range(b)]
        steps_log = []
        for k in range(max(counts)):
            live = [j for j in range(b) if k < counts[j]]
            cond = {name: v[live] for name, v in text.items()}
            # 2. Plan (or take the caller's codes).
            seg_codes = None
            if video.config.use_motion:
                plan_gens = plan_generator if plan_generator is not None else generator
                seg_codes = self._segment_codes(k, live, codes, frames, text_emb, temperature, top_k, plan_gens)
                cond.update(self._motion_condition(seg_codes))
            # 3. Sample the segment's frames from its first frame.
            clip = video.sample(cond, current[live], sampler, steps, guidance, _generator(generator, k), eta=eta)
            steps_log.append({"live": live, "codes": seg_codes})
            # 4. Go on from the last generated frame: float at the model's size, uint8 at the data's for planning.
            nxt = current.clone()
            for n, j in enumerate(live):
                out[j].append(clip[n])
                nxt[j] = clip[n, -1]
                if frames is not None:
                    frames[j] = resize_uint8(to_uint8(clip[n, -1]), self.frame_size)
            current = nxt
        return out, steps_log

    def _segment_counts(self, first, plan_frames, text_emb, segments, codes, sampler: str, eta: float) -> list[int]:
        """Each clip's number of segments, once the inputs are checked."""
        b = first.shape[0]
        self.video.check_first(first)
        counts = [segments] * b if isinstance(segments, int) else list(segments)
        if len(counts) != b or min(counts) < 1:
            raise InputError(f"segments must be >= 1 for each of the {b} clips, got {segments}")
        check_eta(sampler, eta)
        planned = self.video.config.use_motion and codes is None
        if planned and (self.forward is None or plan_frames is None or text_emb is None):
            raise InputError(
                "planning codes needs the forward model, the uint8 first frames and the instruction embedding"
            )
        return counts

    def _segment_codes(self, k, live, codes, frames, text_emb, temperature, top_k, generators) -> torch.Tensor:
        """Segment ``k``'s codes for the clips ``live``: the caller's, or planned from their current frames."""
        if codes is not None:
            return codes(k, live)
        gen = _generator(generators, k)
        return self.plan(np.stack([frames[j] for j in live]), text_emb[live], temperature, top_k, gen)

    def _motion_condition(self, seg_codes: torch.Tensor) -> dict[str, torch.Tensor]:
        """The codes, and with the warp the tracks they decode to at the frames' steps."""
        cond = {CODES: seg_codes}
        c = self.video.config
        if c.geometry == "warp":
            cond[PLAN_TRACKS] = plan_tracks(self.tokenizer, seg_codes, c.horizon, c.future_frames).to(self.device)
        return cond

    @torch.no_grad()
    def __call__(
        self,
        image: np.ndarray,
        prompt: str,
        num_inference_steps: int | None = None,
        guidance_scale: float = 1.0,
        segments: int = 1,
        generator: torch.Generator | None = None,
        sampler: str = "ddim",
        eta: float = 0.0,
        temperature: float = 0.0,
        top_k: int | None = None,
    ) -> VideoPipelineOutput:
        """One clip of ``segments`` motion windows from ``image`` ((H W 3) uint8 RGB at the data's frame size).

        ``num_inference_steps``: denoising steps (default 100 for DDPM, 10 for DDIM);
        ``guidance_scale``: classifier-free guidance (1 = the conditional model).
        """
        # 1. Check inputs.
        image = np.asarray(image)
        if image.dtype != np.uint8 or image.ndim != 3 or image.shape[-1] != 3:
            raise InputError(f"image must be (H W 3) uint8 RGB, got {image.dtype} {image.shape}")
        if tuple(image.shape[:2]) != self.frame_size:
            raise InputError(
                f"image is {image.shape[0]}x{image.shape[1]} (H x W); the models take "
                f"{self.frame_size[0]}x{self.frame_size[1]}: resize it the way the training frames were made"
            )
        if not isinstance(segments, int) or segments < 1:
            raise InputError(f"segments must be an integer >= 1, got {segments!r}")
        # 2. Conditioning.
        text, emb = self.encode_prompt(prompt)
        first = prepare_frames(torch.from_numpy(image).to(self.device), self.video.config.image_size)[None]
        # 3. The chained segments.
        clips, log = self.rollout(
            first,
            image[None],
            text,
            emb,
            segments,
            sampler=sampler,
            steps=num_inference_steps,
            guidance=guidance_scale,
            eta=eta,
            generator=generator,
            temperature=temperature,
            top_k=top_k,
        )
        # 4. Frames, plans and their tracks.
        frames = np.concatenate([to_uint8(first)] + [to_uint8(seg) for seg in clips[0]])
        plans = [step["codes"][0].cpu() for step in log if step["codes"] is not None]
        tracks = [self.decode_tracks(p[None].to(self.device))[0] for p in plans] if self.tokenizer is not None else []
        return VideoPipelineOutput(frames=frames, plans=plans, tracks=tracks)
