"""The motion tokenizer (paper §2.2, Appendix "Motion Tokenization"): tracks -> FSQ codes -> tracks.

Shape legend: b - batch, v - views, t - track frames (horizon T), s - velocity steps (T - 1),
l - codes, n - points, d - hidden width, q - FSQ dimensions, c - window classes (W * W),
p - image tokens.

1. Velocities ``u = diff(tracks)`` over time, in pixels per step.
2. Encoder: every step's velocities of all views and points are one token (Linear to d), plus a
   learned position; a transformer with a causal (default), full or per-step mask.
3. FSQ on a projection to len(levels) dims: one discrete code per step (15 codes at T = 16).
4. Decoder, as the reference builds it: learned step queries, blocks of self-attention -> MLP ->
   cross-attention to the projected codes (no positional embedding on them) -> MLP; each step's
   output ``x`` is broadcast to every (view, point) and refined per point,
   ``x + MLP(cat[x, point emb, view emb])`` (3d -> 256 -> d, ReLU), then a linear layer gives W*W
   logits over the local displacement window (or 2 velocity values for the MSE ablation).
5. Loss: cross-entropy against ``displacement_classes``, views weighted by camera name (paper:
   agentview 0.9, eye_in_hand 0.1).
6. Decoding: argmax -> displacement -> cumulative sum from the frame-0 points (``decode:
   argmax``). ``decode: expected_moving`` keeps the argmax's moving-or-not and moves a moving
   point-step by the expected displacement instead of its most likely class.

Switches beside the paper's recipe (defaults off; see ``TokenizerConfig`` and docs/RESULTS.md,
"Leaving the zero-motion plateau"): ``point_embedding: position`` (each point's embedding is a
learned map of Fourier features of its frame-0 position, so neighbouring points start out alike),
``train_points`` / ``moving_point_fraction`` (decode a sample of each window's points in
training, drawing the points that move at a stated rate), ``focal_gamma``, ``zero_class_weight``,
``velocity_scale``, ``fsq_scale`` and ``decode``.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Literal

import torch
import torch.nn.functional as F
from einops import rearrange
from torch import nn

from amplify_wm.config import require_positive
from amplify_wm.data import keys
from amplify_wm.models.fsq import FSQ
from amplify_wm.models.layers import Block, causal_mask
from amplify_wm.pretrained import PretrainedModel, load_checked
from amplify_wm.tracks.classes import DECODINGS, Decoding, displacement_classes, logits_to_points

RANGE_EPS = 1e-4  # normalised tracks live in [-1, 1]
# Paper ("Implementation details") and reference: the third-person view dominates the loss.
PAPER_VIEW_WEIGHTS = {"agentview": 0.9, "eye_in_hand": 0.1}


def check_tracks(tracks: torch.Tensor, num_views: int, horizon: int, num_points: int) -> None:
    """Assert the one track layout models take: (b v t n 2) finite, normalised (row, col) in [-1, 1]."""
    want = (num_views, horizon, num_points, 2)
    if tracks.ndim != 5 or tuple(tracks.shape[1:]) != want:
        raise ValueError(
            f"tracks have shape {tuple(tracks.shape)}, expected (b, {', '.join(map(str, want))})"
            " = (b v t n 2) normalised (row, col)"
        )
    if not torch.isfinite(tracks).all():
        raise ValueError(f"tracks hold {int((~torch.isfinite(tracks)).sum())} NaN/inf values")
    if tracks.abs().max() > 1 + RANGE_EPS:
        raise ValueError(f"tracks must be normalised to [-1, 1], found |value| up to {float(tracks.abs().max()):.3f}")


@dataclasses.dataclass
class TokenizerConfig:
    """Motion tokenizer; defaults are the paper's (Table "Hyperparameters")."""

    num_views: int = 1  # views tokenized together into one code sequence
    num_points: int = 400  # 20 x 20 grid
    horizon: int = 16  # track frames T; T - 1 velocity steps (ablation: 4 / 8 / 16)
    image_size: tuple[int, int] = (128, 128)  # (H, W) of the frames the tracks live in
    hidden: int = 768  # ablation: 128 ... 1024
    layers: int = 2  # encoder layers
    decoder_layers: int = 1
    heads: int = 8
    dropout: float = 0.1
    fsq_levels: list[int] = dataclasses.field(default_factory=lambda: [8, 8, 6, 5])  # 1920 codes (paper "2048")
    code_length: int | None = None  # codes per window; None = one per velocity step (T - 1)
    encoder_mask: Literal["causal", "full", "per_step"] = "causal"
    decoder: Literal["classification", "regression"] = "classification"  # regression = MSE ablation
    window: int = 15  # W: W x W local displacement classes, +-7 px per step
    # How the classes become tracks (decoding only; training and the codes are the same):
    # "argmax" = the most likely class per point-step (the paper's and the reference's);
    # "expected" = the expected displacement under the classes' softmax; "expected_moving" = the
    # argmax decides whether a point-step moves, a moving one takes the expected displacement.
    decode: Decoding = "argmax"
    head_hidden: int = 256  # width of the per-point MLP (reference: 256)
    views: list[str] | None = None  # camera names in data order (the train command sets them from data.views)
    # Loss weight per camera name. None = the paper's PAPER_VIEW_WEIGHTS when every view is named
    # there (agentview 0.9, eye_in_hand 0.1), else equal weights. Weights follow names, never
    # list positions, so a config with its views swapped gets the same weighting.
    view_weights: dict[str, float] | None = None
    # Cross-entropy weight of the zero-motion (centre) class. 1 = plain cross-entropy, the paper's
    # and the reference's training (it defines a 0.05 weight but never uses it); < 1 shifts the
    # loss towards the ~12 % of point-steps that move.
    zero_class_weight: float = 1.0
    # Each point's decoder embedding: "learned" = one free vector per point id (the paper's and
    # the reference's); "position" = a learned linear map of Fourier features of the point's
    # frame-0 (row, col), so points that sit together start with similar embeddings and what the
    # decoder learns for one point carries to its neighbours.
    point_embedding: Literal["learned", "position"] = "learned"
    position_frequencies: int = 8  # Fourier frequencies per axis for point_embedding: position
    # Training only: decode `train_points` points of every window instead of all (null = all, the
    # paper's). With `moving_point_fraction`, that share of them is drawn from the window's
    # moving points (class != zero motion at some step; all of them if there are fewer) and the
    # rest from its static points; without it, uniformly. Validation always decodes every point.
    train_points: int | None = None
    moving_point_fraction: float | None = None
    focal_gamma: float = 0.0  # focal loss (1 - p)^gamma * CE on every point-step; 0 = plain CE (paper)
    velocity_scale: float = 1.0  # the encoder reads velocities in pixels per step times this
    fsq_scale: float = 1.0  # the encoder's latent is multiplied by this before FSQ's tanh bound
    image_conditioned: bool = False  # ablation "Tracks + Image": encoder also sees ResNet-18 tokens
    vision_weights: Literal["imagenet", "timm", "none"] = "imagenet"  # only with image_conditioned

    def __post_init__(self):
        require_positive(self, "num_views", "num_points", "hidden", "layers", "decoder_layers", "heads")
        if self.horizon < 2:
            raise ValueError(f"horizon must be >= 2, got {self.horizon}")
        if self.hidden % self.heads:
            raise ValueError(f"hidden ({self.hidden}) must be divisible by heads ({self.heads})")
        if self.window < 3 or self.window % 2 == 0:
            raise ValueError(f"window must be odd and >= 3, got {self.window}")
        if self.code_length is not None and self.code_length < 1:
            raise ValueError(f"code_length must be >= 1 or null, got {self.code_length}")
        if not 0.0 < self.zero_class_weight <= 1.0:
            raise ValueError(f"zero_class_weight must be in (0, 1], got {self.zero_class_weight}")
        if self.position_frequencies < 1:
            raise ValueError(f"position_frequencies must be >= 1, got {self.position_frequencies}")
        self._check_point_sampling()
        if not 0.0 <= self.focal_gamma <= 10.0:
            raise ValueError(f"focal_gamma must be in [0, 10], got {self.focal_gamma}")
        for name in ("velocity_scale", "fsq_scale"):
            if not 0.0 < getattr(self, name) <= 100.0:
                raise ValueError(f"{name} must be in (0, 100], got {getattr(self, name)}")
        if self.head_hidden < 1:
            raise ValueError(f"head_hidden must be >= 1, got {self.head_hidden}")
        self._check_views()
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"dropout must be in [0, 1), got {self.dropout}")
        # The YAML loader checks these Literals; a config built in Python must not silently
        # fall through to the regression decoder on a typo.
        for name, allowed in (
            ("encoder_mask", ("causal", "full", "per_step")),
            ("decoder", ("classification", "regression")),
            ("vision_weights", ("imagenet", "timm", "none")),
            ("point_embedding", ("learned", "position")),
            ("decode", DECODINGS),
        ):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {list(allowed)}, got {getattr(self, name)!r}")
        if self.decoder == "regression" and self.decode != "argmax":
            raise ValueError(
                f"decode {self.decode!r} needs decoder: classification (a regression decoder has no classes)"
            )

    def _check_point_sampling(self) -> None:
        """The training points drawn per window, and the share of them that must move."""
        if self.train_points is not None and not 1 <= self.train_points <= self.num_points:
            raise ValueError(
                f"train_points must be in [1, num_points = {self.num_points}] or null, got {self.train_points}"
            )
        if self.moving_point_fraction is not None:
            if self.train_points is None:
                raise ValueError("moving_point_fraction draws from the train_points sample: set train_points too")
            if not 0.0 < self.moving_point_fraction <= 1.0:
                raise ValueError(f"moving_point_fraction must be in (0, 1] or null, got {self.moving_point_fraction}")
            if round(self.moving_point_fraction * self.train_points) < 1:
                raise ValueError(
                    f"moving_point_fraction {self.moving_point_fraction} of train_points "
                    f"{self.train_points} draws no moving point: raise either"
                )

    def _check_views(self) -> None:
        """The cameras by name, and the loss weight of each."""
        if self.views is not None:
            if len(self.views) != self.num_views or len(set(self.views)) != len(self.views):
                raise ValueError(f"views must name {self.num_views} distinct cameras (num_views), got {self.views}")
        if self.view_weights is not None:
            if self.views is None:
                raise ValueError(
                    "view_weights are given by camera name: set views too (the train command "
                    "takes them from data.views)"
                )
            if set(self.view_weights) != set(self.views):
                raise ValueError(
                    f"view_weights must name exactly the views {self.views}, got {sorted(self.view_weights)}"
                )
            w = list(self.view_weights.values())
            if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in w) or min(w) < 0 or sum(w) <= 0:
                raise ValueError(f"view_weights must be non-negative numbers, not all zero, got {self.view_weights}")

    @property
    def steps(self) -> int:
        return self.horizon - 1

    @property
    def codes(self) -> int:
        return self.code_length or self.steps

    @property
    def weights(self) -> list[float]:
        """Normalised loss weight of each view, in ``views`` order (see ``view_weights``)."""
        if self.view_weights is not None:
            w = [float(self.view_weights[v]) for v in self.views]
        elif self.views is not None and all(v in PAPER_VIEW_WEIGHTS for v in self.views):
            w = [PAPER_VIEW_WEIGHTS[v] for v in self.views]
        else:
            w = [1.0] * self.num_views
        return [x / sum(w) for x in w]


class MotionTokenizer(PretrainedModel):
    model_type = "tokenizer"
    config_class = TokenizerConfig

    def __init__(self, config: TokenizerConfig):
        super().__init__(config)
        c = config
        d, s, v, n = c.hidden, c.steps, c.num_views, c.num_points
        self.fsq = FSQ(c.fsq_levels)
        # 1. Encoder.
        self.vel_in = nn.Linear(v * n * 2, d)
        self.enc_pos = nn.Parameter(torch.randn(s, d) * 0.02)
        self.encoder = nn.ModuleList(Block(d, c.heads, c.dropout) for _ in range(c.layers))
        self.enc_norm = nn.LayerNorm(d)
        self.to_fsq = nn.Linear(d, self.fsq.dim)
        self.vision = None
        if c.image_conditioned:
            from amplify_wm.models.encoders import ResNet18Tokens

            self.vision = ResNet18Tokens(c.vision_weights, frozen=True)
            self.img_in = nn.Linear(self.vision.out_dim, d)
            self.img_pos = nn.Parameter(torch.randn(v * self.vision.num_tokens, d) * 0.02)
        self.register_buffer("enc_mask", self._encoder_mask(), persistent=False)
        # 2. Decoder.
        self.from_fsq = nn.Linear(self.fsq.dim, d)  # the reference: no positional embedding on the codes
        self.queries = nn.Parameter(torch.randn(s, d) * 0.02)
        self.decoder = nn.ModuleList(Block(d, c.heads, c.dropout, cross=True) for _ in range(c.decoder_layers))
        self.dec_norm = nn.LayerNorm(d)
        if c.point_embedding == "learned":
            self.point_emb = nn.Parameter(torch.randn(n, d) * 0.02)
        else:  # a map of Fourier features of each point's frame-0 position (sin, cos per axis)
            self.point_pos = nn.Linear(4 * c.position_frequencies, d)
            freqs = math.pi * 2.0 ** torch.arange(c.position_frequencies, dtype=torch.float32) / 2
            self.register_buffer("pos_freqs", freqs, persistent=False)
        self.view_emb = nn.Parameter(torch.randn(v, d) * 0.02)
        self.head_in = nn.Linear(3 * d, c.head_hidden)  # on cat[x, point emb, view emb]
        self.head_mid = nn.Linear(c.head_hidden, d)
        self.head_out = nn.Linear(d, c.window**2 if c.decoder == "classification" else 2)
        self.register_buffer("view_weights", torch.tensor(c.weights), persistent=False)
        self.register_buffer("px_per_unit", torch.tensor(c.image_size, dtype=torch.float32) / 2, persistent=False)

    @property
    def codebook_size(self) -> int:
        return self.fsq.codebook_size

    def _encoder_mask(self) -> torch.Tensor:
        """(m m) bool over [image tokens | velocity steps]; image tokens never see the velocities."""
        c = self.config
        s = c.steps
        p = c.num_views * self.vision.num_tokens if self.vision is not None else 0
        steps = {
            "causal": causal_mask(s),
            "full": torch.ones(s, s, dtype=torch.bool),
            "per_step": torch.eye(s, dtype=torch.bool),
        }[c.encoder_mask]
        mask = torch.zeros(p + s, p + s, dtype=torch.bool)
        mask[:p, :p] = True
        mask[p:, :p] = True
        mask[p:, p:] = steps
        return mask

    # ------------------------------------------------------------------ checks
    def check_tracks(self, tracks: torch.Tensor) -> None:
        check_tracks(tracks, self.config.num_views, self.config.horizon, self.config.num_points)

    # ------------------------------------------------------------------ encoder
    def encode_latent(self, tracks: torch.Tensor, images: torch.Tensor | None = None) -> torch.Tensor:
        """(b v t n 2) tracks -> (b l q) continuous latents before quantisation."""
        self.check_tracks(tracks)
        c = self.config
        vel = (tracks[:, :, 1:] - tracks[:, :, :-1]) * (self.px_per_unit * c.velocity_scale)  # (b v s n 2) px per step
        x = self.vel_in(rearrange(vel, "b v s n two -> b s (v n two)")) + self.enc_pos  # (b s d)
        p = 0
        if self.vision is not None:
            if images is None:
                raise ValueError("this tokenizer is image-conditioned: the batch needs images")
            from amplify_wm.models.encoders import check_images

            check_images(images, c.image_size, c.num_views)
            img = self.img_in(self.vision(images, c.num_views)) + self.img_pos  # (b p d)
            p = img.shape[1]
            x = torch.cat([img, x], dim=1)
        for block in self.encoder:
            x = block(x, mask=self.enc_mask)
        x = self.enc_norm(x[:, p:])  # (b s d)
        if c.codes != c.steps:  # code-length ablation: resample the step sequence to l positions
            x = rearrange(
                F.interpolate(rearrange(x, "b s d -> b d s"), size=c.codes, mode="linear", align_corners=True),
                "b d l -> b l d",
            )
        return self.to_fsq(x) * c.fsq_scale  # (b l q)

    def quantize(self, tracks: torch.Tensor, images: torch.Tensor | None = None):
        """(b v t n 2) -> codes (b l q) in [-1, 1] (straight-through) and indices (b l) int64."""
        return self.fsq(self.encode_latent(tracks, images))

    @torch.no_grad()
    def encode(self, tracks: torch.Tensor, images: torch.Tensor | None = None) -> torch.Tensor:
        """(b v t n 2) tracks -> (b l) int64 code indices in [0, codebook_size)."""
        return self.quantize(tracks, images)[1]

    # ------------------------------------------------------------------ decoder
    def point_features(
        self,
        start: torch.Tensor | None,  # (b v n 2) frame-0 normalised (row, col); needed for "position"
        points: torch.Tensor | None = None,  # (b k) int64 indices of the points to decode; None = all
    ) -> torch.Tensor:  # (b|1 v|1 k d) each decoded point's embedding
        """The decoder's per-point embedding: a learned vector per id, or a map of its position."""
        if self.config.point_embedding == "learned":
            emb = self.point_emb[None, None]  # (1 1 n d)
            if points is not None:
                emb = self.point_emb[points][:, None]  # (b 1 k d)
            return emb
        if start is None:
            raise ValueError("point_embedding 'position' decodes from the frame-0 points: pass start (b v n 2)")
        c = self.config
        if start.ndim != 4 or tuple(start.shape[1:]) != (c.num_views, c.num_points, 2):
            raise ValueError(f"start has shape {tuple(start.shape)}, expected (b, {c.num_views}, {c.num_points}, 2)")
        if points is not None:  # (b v k 2): the sampled points of every view
            start = torch.gather(start, 2, points[:, None, :, None].expand(-1, start.shape[1], -1, 2))
        angles = start.float()[..., None] * self.pos_freqs  # (b v k 2 f)
        feats = torch.cat([angles.sin(), angles.cos()], dim=-1).flatten(-2)  # (b v k 4f)
        return self.point_pos(feats.to(self.point_pos.weight.dtype))  # (b v k d)

    def decode_logits(
        self,
        codes: torch.Tensor,  # (b l q)
        start: torch.Tensor | None = None,  # (b v n 2) frame-0 points (point_embedding: position)
        points: torch.Tensor | None = None,  # (b k) int64: decode only these points (training)
    ) -> torch.Tensor:
        """(b l q) codes -> (b v s k c) logits (classification) or (b v s k 2) px velocities (regression).

        k = every point (n), or the ``points`` asked for.
        """
        c = self.config
        b = codes.shape[0]
        memory = self.from_fsq(codes)  # (b l d)
        x = self.queries.expand(b, -1, -1)  # (b s d)
        for block in self.decoder:
            x = block(x, memory=memory)
        x = self.dec_norm(x)
        # Per point: x + MLP(cat[x, point, view]). The first linear layer of the MLP splits over
        # the concatenation, so it runs on (b s d), (k d) and (v d) apart and the parts are
        # broadcast-added, instead of on a (b v s k 3d) concatenated copy.
        d = c.hidden
        w_x, w_p, w_v = self.head_in.weight.split(d, dim=1)  # each (head_hidden d)
        h = (
            F.linear(x, w_x, self.head_in.bias)[:, None, :, None]  # (b 1 s 1 f)
            + F.linear(self.point_features(start, points), w_p)[:, :, None]  # (b|1 v|1 1 k f)
            + F.linear(self.view_emb, w_v)[None, :, None, None]
        )  # (1 v 1 1 f)
        y = x[:, None, :, None] + self.head_mid(F.relu(h))  # (b v s k d)
        return self.head_out(y)

    def sample_points(
        self,
        target: torch.Tensor,  # (b v s n) displacement classes
    ) -> torch.Tensor:  # (b k) int64 point indices, k = train_points
        """The points one training window decodes (``train_points``, ``moving_point_fraction``).

        Moving = some step of some view leaves the zero-motion class. With a fraction f, each
        window draws round(f * k) of its moving points (all of them if it has fewer) and fills
        the rest with static ones (or with more moving ones when it has too few static points).
        """
        c = self.config
        b, n, k = target.shape[0], target.shape[-1], c.train_points
        noise = torch.rand(b, n, device=target.device)
        if c.moving_point_fraction is None:
            return noise.argsort(dim=1)[:, :k]
        moving = (target != c.window**2 // 2).any(dim=2).any(dim=1)  # (b n)
        n_moving = moving.sum(dim=1, keepdim=True)  # (b 1)
        want = round(c.moving_point_fraction * k)
        take_moving = torch.maximum(torch.clamp(n_moving, max=want), k - (n - n_moving))  # (b 1)
        # Random order within each group: moving points first, then static ones; keep the first
        # take_moving of the moving and the first k - take_moving of the static points.
        order_moving = torch.where(moving, noise, noise + 2).argsort(dim=1)  # moving points lead
        order_static = torch.where(moving, noise + 2, noise).argsort(dim=1)  # static points lead
        slot = torch.arange(k, device=target.device)[None]  # (1 k)
        return torch.where(
            slot < take_moving, order_moving[:, :k], order_static.gather(1, (slot - take_moving).clamp(min=0))
        )

    def indices_to_codes(self, indices: torch.Tensor) -> torch.Tensor:
        if (
            indices.dtype not in (torch.int32, torch.int64)
            or indices.ndim != 2
            or indices.shape[1] != self.config.codes
        ):
            raise ValueError(
                f"indices have {indices.dtype} {tuple(indices.shape)}, expected int64 (b, {self.config.codes})"
            )
        return self.fsq.indices_to_codes(indices).to(self.from_fsq.weight.dtype)

    @torch.no_grad()
    def code_table(self) -> torch.Tensor:
        """(k d) the input vector of every code: FSQ code -> the decoder's input projection.

        The reference feeds these (frozen) vectors to the forward model as its code embeddings.
        """
        indices = torch.arange(self.codebook_size, device=self.from_fsq.weight.device)[None]  # (1 k)
        return self.from_fsq(self.fsq.indices_to_codes(indices).to(self.from_fsq.weight.dtype))[0]

    @torch.no_grad()
    def decode(self, indices: torch.Tensor, start: torch.Tensor, decode: str | None = None) -> torch.Tensor:
        """(b l) code indices + (b v n 2) frame-0 points -> (b v t n 2) tracks.

        ``decode``: how the classes become tracks (``DECODINGS``); None = the config's.
        """
        return self.decode_each(indices, start, (decode,))[decode]

    @torch.no_grad()
    def decode_each(self, indices: torch.Tensor, start: torch.Tensor, decodes) -> dict:
        """``decode`` by each of ``decodes`` (None = the config's), the decoder run once: decoding -> tracks."""
        out = self.decode_logits(self.indices_to_codes(indices), start)
        return {d: self._to_points(out, start, d) for d in decodes}

    def use_decoding(self, decode: str | None) -> None:
        """Decode this tokenizer's classes by ``decode`` from now on (None: keep the config's); the
        weights, the codes and the saved model are unchanged."""
        if decode is not None and decode != self.config.decode:
            self.config = dataclasses.replace(self.config, decode=decode)  # validated as a config

    def _to_points(self, out: torch.Tensor, start: torch.Tensor, decode: str | None = None) -> torch.Tensor:
        c = self.config
        if c.decoder == "classification":
            return logits_to_points(out, start, c.image_size, c.window, decode or c.decode)
        vel = out.float() / self.px_per_unit  # (b v s n 2) normalised per step
        return torch.cat([start[:, :, None], start[:, :, None] + vel.cumsum(dim=2)], dim=2)

    @torch.no_grad()
    def reconstruct(self, tracks: torch.Tensor, images: torch.Tensor | None = None) -> torch.Tensor:
        """(b v t n 2) -> (b v t n 2) through the codes (for evaluation)."""
        return self.reconstruct_with_indices(tracks, images)[0]

    @torch.no_grad()
    def reconstruct_with_indices(self, tracks: torch.Tensor, images: torch.Tensor | None = None):
        """(b v t n 2) -> reconstructed (b v t n 2) and the (b l) code indices, encoding once."""
        recon, indices = self.reconstruct_each(tracks, images, (None,))
        return recon[None], indices

    @torch.no_grad()
    def reconstruct_each(self, tracks: torch.Tensor, images: torch.Tensor | None, decodes) -> tuple[dict, torch.Tensor]:
        """{decoding: reconstructed (b v t n 2)} for each of ``decodes`` (None = the config's) and the (b l)
        code indices, encoding and running the decoder once."""
        codes, indices = self.quantize(tracks, images)
        start = tracks[:, :, 0]  # (b v n 2)
        out = self.decode_logits(codes, start)
        return {d: self._to_points(out, start, d) for d in decodes}, indices

    # ------------------------------------------------------------------ training
    def forward(self, batch: dict) -> tuple[torch.Tensor, dict]:
        c = self.config
        tracks = batch[keys.TRACKS]  # (b v t n 2)
        codes, indices = self.quantize(tracks, batch.get(keys.IMAGES))
        start = tracks[:, :, 0]  # (b v n 2)
        points = None  # every point, or the training sample of them
        if c.decoder == "classification":
            target = displacement_classes(tracks, c.image_size, c.window)  # (b v s n)
            if self.training and c.train_points is not None:
                points = self.sample_points(target)  # (b k)
                target = target.gather(3, points[:, None, None].expand(*target.shape[:3], -1))  # (b v s k)
            out = self.decode_logits(codes, start, points)  # (b v s k c)
            # Classes on the last axis, flattened: no permuted copy of the (b v s k c) logits.
            per = F.cross_entropy(out.float().flatten(0, -2), target.flatten(), reduction="none").view(target.shape)
            if c.focal_gamma:  # focal loss: (1 - p_target)^gamma down-weights the point-steps already right
                per = per * (1 - torch.exp(-per.detach())).pow(c.focal_gamma)
            if c.zero_class_weight != 1.0:  # down-weight the static points' centre class
                per = per * torch.where(target == c.window**2 // 2, c.zero_class_weight, 1.0)
            correct = (out.argmax(-1) == target).float()
        else:
            if self.training and c.train_points is not None:
                points = torch.rand(tracks.shape[0], c.num_points, device=tracks.device).argsort(dim=1)[
                    :, : c.train_points
                ]
            out = self.decode_logits(codes, start, points)  # (b v s k 2)
            target = (tracks[:, :, 1:] - tracks[:, :, :-1]) * self.px_per_unit  # (b v s n 2) px
            if points is not None:
                target = target.gather(3, points[:, None, None, :, None].expand(*target.shape[:3], -1, 2))
            per = (out.float() - target).pow(2).mean(-1)
            correct = ((out.float() - target).abs() < 0.5).all(-1).float()
        loss = (per.mean(dim=(2, 3)) * self.view_weights).sum(-1).mean()  # views weighted, then batch mean
        metrics = {"accuracy": correct.mean().detach()}
        if not self.training:  # evaluation: reconstruction in pixel space, as the paper reports it
            from amplify_wm.metrics import moving_points, track_metrics

            # The config's decoding; the paper's argmax beside it (prefix argmax_) when that differs.
            moving = moving_points(tracks, c.image_size)
            m = int(moving.sum())
            metrics["_weights"] = {}
            decodings = {"": None} | (
                {"argmax_": "argmax"} if c.decoder == "classification" and c.decode != "argmax" else {}
            )
            for prefix, decode in decodings.items():
                recon = self._to_points(out, start, decode)
                metrics.update({prefix + k: v for k, v in track_metrics(recon, tracks, c.image_size).items()})
                # The same on the points that move (~8 % on Meta-World), where zero motion is wrong,
                # weighted by their point-steps when the trainer averages over batches.
                scores = (
                    track_metrics(recon, tracks, c.image_size, valid=moving)
                    if m
                    else {"mse": float("nan"), "pixel_accuracy": float("nan"), "delta_auc": float("nan")}
                )
                metrics.update({f"{prefix}moving_{k}": v for k, v in scores.items()})
                metrics["_weights"].update({f"{prefix}moving_{k}": m for k in scores})
            metrics["codes_used_in_batch"] = float(indices.unique().numel())
        return loss, metrics


def load_tokenizer(path: str | Path, expect_fingerprint: str | None = None) -> tuple[MotionTokenizer, str]:
    """The motion tokenizer at ``path`` and its fingerprint. With ``expect_fingerprint`` (what a model
    built on a tokenizer recorded), another tokenizer is an error: its codes would mean something else."""
    return load_checked(
        path,
        MotionTokenizer,
        expect_fingerprint,
        what="tokenizer",
        why="its codes would mean something else; pass --tokenizer with the right one",
    )
