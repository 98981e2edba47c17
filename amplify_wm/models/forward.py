"""Forward dynamics (paper §2.3): image + language -> motion codes, autoregressively.

Shape legend: b - batch, v - views, p - image tokens (all views), e - text embedding width,
l - codes, s - sequence positions, d - hidden width, k - codebook size, t - track frames,
n - points.

Sequence: [image tokens | text token | SOS | codes]. A prefix-LM mask: the conditioning tokens
(image + text) see each other and nothing after them; SOS and the codes are causal, and all of
them see the whole conditioning. The output at SOS predicts code 0, the output at code i
predicts code i + 1; cross-entropy against the frozen tokenizer's indices.

Code inputs (``code_inputs``): the reference embeds each code by the frozen tokenizer's own code
vector (FSQ code -> the tokenizer decoder's input projection), kept here as a fixed table filled
from the tokenizer (``set_code_table``) and projected to the model width when the widths differ;
``learned`` is a trainable ``nn.Embedding`` instead.

Sampling keeps a key/value cache: the conditioning and SOS are run once, then every new code
costs one position (the reference recomputes the whole sequence for each token; that path is
kept as ``use_cache=False`` to check equality and to benchmark against).

``TrackRegressor`` is the pixel-space baseline (ATM-style) with the same conditioning: learned
step queries after [image | text] regress every point's coordinates with MSE.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import torch
import torch.nn.functional as F
from einops import rearrange
from torch import nn

from amplify_wm.config import require_positive
from amplify_wm.data import keys
from amplify_wm.models.encoders import ConvTokens, ResNet18Tokens, check_images, random_shift
from amplify_wm.models.layers import Block, KVCache, causal_mask
from amplify_wm.models.tokenizer import check_tracks
from amplify_wm.pretrained import PretrainedModel

CODES = "codes"  # batch key: (b l) int64 target indices from the frozen tokenizer
TEXT_EMB = "text_emb"  # batch key: (b e) float32 instruction embedding (cached per instruction)
IMAGE_FEATURES = "image_features"  # batch key: (b p 512) cached frozen-encoder tokens (optional)


@dataclasses.dataclass
class ConditioningConfig:
    """Image and language conditioning shared by the forward model and the regression baseline."""

    num_views: int = 1
    image_size: tuple[int, int] = (128, 128)
    text_dim: int = 384  # width of the instruction embedding (MiniLM 384, T5-small 512)
    # Pretrained encoder weights (local files only): imagenet = torchvision's, timm = the
    # reference's (timm resnet18.a1_in1k), none = random init (trained, or a frozen-random ablation).
    vision_weights: Literal["imagenet", "timm", "none"] = "imagenet"  # paper: ImageNet ResNet-18
    vision_weights_path: str | None = None  # default: the torch hub cache / the Hugging Face cache
    # Pixel convention: auto follows the weights (imagenet -> mean/std with antialiased resize;
    # timm and none -> the reference's [0, 1] pixels, plain resize); see amplify_wm.models.encoders.
    vision_input: Literal["auto", "imagenet", "unit"] = "auto"
    vision_frozen: bool = True  # paper: frozen (ablation: fine-tuned)
    vision_input_size: int = 224  # frames are resized to this (reference: 128 -> 224, 7 x 7 tokens)
    vision_tokens: Literal["patch", "pooled"] = "patch"  # ablation: one pooled token per view
    # resnet18 = the paper's encoder; cnn = a compact CNN trained from scratch (ConvTokens: 4
    # stride-2 convolutions, 8 x 8 tokens at 128 px, no resize) for CPUs without pretrained weights.
    vision_arch: Literal["resnet18", "cnn"] = "resnet18"
    vision_width: int = 128  # channels of the compact CNN's tokens
    # Learning rate of a trained encoder as a share of train.lr (e.g. 0.1 for a ResNet-18 that
    # should move slowly); 1 = the same as the rest of the model.
    vision_lr_scale: float = 1.0
    # Random-shift augmentation (DrQ) of the frames while training, up to this many pixels each
    # way (0 = off). Never applied in evaluation, nor to cached frozen-encoder tokens.
    augment_shift: int = 0

    def __post_init__(self):
        for name, allowed in (("vision_arch", ("resnet18", "cnn")), ("vision_tokens", ("patch", "pooled"))):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {list(allowed)}, got {getattr(self, name)!r}")
        if self.vision_arch == "cnn" and (self.vision_frozen or self.vision_weights != "none"):
            raise ValueError(
                "the compact CNN has no pretrained weights: set vision_weights none and vision_frozen false to train it"
            )
        if self.augment_shift < 0:
            raise ValueError(f"augment_shift must be >= 0, got {self.augment_shift}")
        if self.augment_shift and self.vision_frozen:
            raise ValueError(
                "augment_shift needs a trained encoder (vision_frozen false): a frozen encoder's "
                "tokens are cached once, so there are no frames to shift"
            )
        if not self.vision_lr_scale > 0:
            raise ValueError(f"vision_lr_scale must be > 0, got {self.vision_lr_scale}")
        if self.vision_width < 8:
            raise ValueError(f"vision_width must be >= 8, got {self.vision_width}")


@dataclasses.dataclass
class ForwardConfig:
    """Forward dynamics model (paper Table "Hyperparameters": 8 layers, 8 heads, hidden 768, 70M)."""

    cond: ConditioningConfig = dataclasses.field(default_factory=ConditioningConfig)
    codebook_size: int = 1920  # of the tokenizer (FSQ [8, 8, 6, 5])
    code_length: int = 15  # codes per window, of the tokenizer
    hidden: int = 768
    layers: int = 8
    heads: int = 8
    dropout: float = 0.1
    # How a code enters the sequence: "tokenizer" = the frozen tokenizer's code vectors (the
    # reference's, default); "learned" = a trainable embedding table.
    code_inputs: Literal["tokenizer", "learned"] = "tokenizer"
    code_dim: int = 768  # width of the tokenizer's code vectors (its hidden size; set from the tokenizer)
    # The tokenizer whose codes this model predicts: model dir and a fingerprint of its weights
    # and config, checked whenever the two are used together.
    tokenizer_path: str = ""
    tokenizer_fingerprint: str = ""

    def __post_init__(self):
        require_positive(self, "codebook_size", "code_length", "hidden", "layers", "heads", "code_dim")
        if self.hidden % self.heads:
            raise ValueError(f"hidden ({self.hidden}) must be divisible by heads ({self.heads})")
        if self.code_inputs not in ("tokenizer", "learned"):
            raise ValueError(f"code_inputs must be 'tokenizer' or 'learned', got {self.code_inputs!r}")


@dataclasses.dataclass
class RegressorConfig:
    """Direct pixel-space track regression (ATM-style baseline), same conditioning as the forward model."""

    cond: ConditioningConfig = dataclasses.field(default_factory=ConditioningConfig)
    horizon: int = 16
    num_points: int = 400
    hidden: int = 768
    layers: int = 8
    heads: int = 8
    dropout: float = 0.1


class Conditioning(nn.Module):
    """Images (or cached image tokens) + instruction embedding -> (b, p + 1, d) conditioning tokens."""

    def __init__(self, cfg: ConditioningConfig, hidden: int):
        super().__init__()
        self.cfg = cfg
        if cfg.vision_arch == "cnn":
            self.vision = ConvTokens(cfg.image_size, cfg.vision_width, pooled=cfg.vision_tokens == "pooled")
        else:
            self.vision = ResNet18Tokens(
                cfg.vision_weights,
                frozen=cfg.vision_frozen,
                input_size=cfg.vision_input_size,
                pooled=cfg.vision_tokens == "pooled",
                input_convention=cfg.vision_input,
                weights_path=cfg.vision_weights_path,
            )
        self.num_image_tokens = cfg.num_views * self.vision.num_tokens
        self.img_in = nn.Linear(self.vision.out_dim, hidden)
        self.img_pos = nn.Parameter(torch.randn(self.num_image_tokens, hidden) * 0.02)
        self.text_in = nn.Linear(cfg.text_dim, hidden)
        self.text_pos = nn.Parameter(torch.randn(1, hidden) * 0.02)

    @property
    def length(self) -> int:
        return self.num_image_tokens + 1

    def lr_scales(self, prefix: str = "cond.") -> dict[str, float]:
        """Learning-rate multipliers by parameter-name prefix (read by the trainer's optimizer)."""
        return {f"{prefix}vision.": self.cfg.vision_lr_scale} if self.cfg.vision_lr_scale != 1.0 else {}

    def image_tokens(self, images: torch.Tensor) -> torch.Tensor:
        """(b v H W 3) uint8 -> (b p 512) encoder tokens (what the feature cache stores)."""
        check_images(images, self.cfg.image_size, self.cfg.num_views)
        return self.vision(images, self.cfg.num_views)

    def forward(self, batch: dict) -> torch.Tensor:
        feats = batch.get(IMAGE_FEATURES)
        if feats is None:
            if keys.IMAGES not in batch:
                raise ValueError(f"the batch needs '{keys.IMAGES}' (b v H W 3) uint8 or cached '{IMAGE_FEATURES}'")
            images = batch[keys.IMAGES]
            if self.training and self.cfg.augment_shift:
                check_images(images, self.cfg.image_size, self.cfg.num_views)
                images = random_shift(images, self.cfg.augment_shift)
            feats = self.image_tokens(images)
        elif tuple(feats.shape[1:]) != (self.num_image_tokens, self.vision.out_dim):
            raise ValueError(
                f"{IMAGE_FEATURES} have shape {tuple(feats.shape)}, expected "
                f"(b, {self.num_image_tokens}, {self.vision.out_dim})"
            )
        text = batch.get(TEXT_EMB)
        if text is None or text.ndim != 2 or text.shape[1] != self.cfg.text_dim:
            got = None if text is None else tuple(text.shape)
            raise ValueError(f"'{TEXT_EMB}' must be (b, {self.cfg.text_dim}) instruction embeddings, got {got}")
        img = self.img_in(feats.to(self.img_in.weight.dtype)) + self.img_pos  # (b p d)
        txt = self.text_in(text.to(self.text_in.weight.dtype))[:, None] + self.text_pos  # (b 1 d)
        return torch.cat([img, txt], dim=1)


def prefix_lm_mask(prefix: int, causal: int, device=None) -> torch.Tensor:
    """(s s) bool, s = prefix + causal: the prefix sees itself only; causal tokens see the prefix and their past."""
    s = prefix + causal
    mask = torch.zeros(s, s, dtype=torch.bool, device=device)
    mask[:, :prefix] = True
    mask[:prefix, prefix:] = False
    mask[prefix:, prefix:] = causal_mask(causal, device)
    return mask


class ForwardModel(PretrainedModel):
    model_type = "forward"
    config_class = ForwardConfig

    def __init__(self, config: ForwardConfig):
        super().__init__(config)
        c = config
        self.cond = Conditioning(c.cond, c.hidden)
        self.sos = nn.Parameter(torch.randn(1, 1, c.hidden) * 0.02)
        if c.code_inputs == "learned":
            self.code_emb = nn.Embedding(c.codebook_size, c.hidden)
        else:  # the frozen tokenizer's code vectors, saved with the model (a buffer, never trained)
            self.register_buffer("code_table", torch.zeros(c.codebook_size, c.code_dim))
            self.code_proj = nn.Linear(c.code_dim, c.hidden) if c.code_dim != c.hidden else nn.Identity()
        self.code_pos = nn.Parameter(torch.randn(c.code_length, c.hidden) * 0.02)  # SOS, code 0 .. l-2
        self.blocks = nn.ModuleList(Block(c.hidden, c.heads, c.dropout) for _ in range(c.layers))
        self.norm = nn.LayerNorm(c.hidden)
        self.head = nn.Linear(c.hidden, c.codebook_size)
        self.register_buffer("mask", prefix_lm_mask(self.cond.length, c.code_length), persistent=False)

    def _run(
        self, x: torch.Tensor, mask: torch.Tensor | None, cache: KVCache | None = None, last: bool = False
    ) -> torch.Tensor:
        """(b s d) inputs -> (b s k) logits, or (b 1 k) of the last position only when sampling."""
        for i, block in enumerate(self.blocks):
            x = block(x, mask=mask, cache=cache, layer=i)
        return self.head(self.norm(x[:, -1:] if last else x))

    def lr_scales(self) -> dict[str, float]:
        return self.cond.lr_scales()

    def set_code_table(self, table: torch.Tensor) -> None:
        """Fill the code-vector table from the tokenizer (``MotionTokenizer.code_table()``, (k d))."""
        c = self.config
        if c.code_inputs != "tokenizer":
            raise ValueError("this forward model learns its code embeddings (code_inputs = 'learned')")
        if tuple(table.shape) != (c.codebook_size, c.code_dim):
            raise ValueError(f"code table has shape {tuple(table.shape)}, expected ({c.codebook_size}, {c.code_dim})")
        self.code_table.copy_(table.detach())

    def _code_inputs(self, codes: torch.Tensor, start: int) -> torch.Tensor:
        """Embeddings of codes that sit at causal positions start+1 ... (position 0 is SOS)."""
        if self.config.code_inputs == "learned":
            emb = self.code_emb(codes)
        else:
            emb = self.code_proj(F.embedding(codes, self.code_table))
        return emb + self.code_pos[start + 1 : start + 1 + codes.shape[1]]

    def check_codes(self, codes: torch.Tensor) -> None:
        c = self.config
        if codes.ndim != 2 or codes.shape[1] != c.code_length or codes.dtype != torch.int64:
            raise ValueError(f"'{CODES}' have {codes.dtype} {tuple(codes.shape)}, expected int64 (b, {c.code_length})")
        if codes.min() < 0 or codes.max() >= c.codebook_size:
            raise ValueError(
                f"codes must be in [0, {c.codebook_size}), got [{int(codes.min())}, {int(codes.max())}]"
                " - from another tokenizer?"
            )

    def code_logits(self, batch: dict, codes: torch.Tensor) -> torch.Tensor:
        """(b l k) logits of every code position, teacher-forced on ``codes`` (b l): position i
        predicts code i from the conditioning and codes 0 .. i-1."""
        self.check_codes(codes)
        cond = self.cond(batch)  # (b p+1 d)
        b = codes.shape[0]
        x = torch.cat([cond, self.sos.expand(b, -1, -1) + self.code_pos[:1], self._code_inputs(codes[:, :-1], 0)], 1)
        return self._run(x, self.mask)[:, self.cond.length :]

    def forward(self, batch: dict) -> tuple[torch.Tensor, dict]:
        codes = batch[CODES]  # (b l)
        logits = self.code_logits(batch, codes)
        loss = F.cross_entropy(logits.float().flatten(0, 1), codes.flatten())
        return loss, {"token_accuracy": (logits.argmax(-1) == codes).float().mean().detach()}

    @staticmethod
    def _pick(logits: torch.Tensor, temperature: float, top_k: int | None, generator) -> torch.Tensor:
        """(b k) logits -> (b) next codes: greedy at temperature 0, else sampled (optionally top-k)."""
        if temperature == 0:
            return logits.argmax(-1)
        logits = logits.float() / temperature
        if top_k is not None:
            kth = logits.topk(top_k, dim=-1).values[:, -1:]
            logits = logits.masked_fill(logits < kth, float("-inf"))
        return torch.multinomial(logits.softmax(-1), 1, generator=generator)[:, 0]

    @torch.no_grad()
    def generate(
        self,
        batch: dict,
        temperature: float = 0.0,
        top_k: int | None = None,
        use_cache: bool = True,
        generator: torch.Generator | None = None,
    ) -> torch.Tensor:
        """A motion plan: (b l) int64 code indices, given images (or features) and instruction embeddings."""
        if temperature < 0:
            raise ValueError(f"temperature must be >= 0, got {temperature}")
        if top_k is not None and not 1 <= top_k <= self.config.codebook_size:
            raise ValueError(f"top_k must be in [1, {self.config.codebook_size}], got {top_k}")
        c = self.config
        cond = self.cond(batch)  # (b p+1 d)
        b, p = cond.shape[0], cond.shape[1]
        prefix = torch.cat([cond, self.sos.expand(b, -1, -1) + self.code_pos[:1]], dim=1)  # (b p+1+1 d)
        out = torch.empty(b, c.code_length, dtype=torch.int64, device=cond.device)
        # Allocated once for the whole plan: each step writes only its own keys and values.
        cache = KVCache(capacity=p + c.code_length) if use_cache else None
        # 1. The conditioning and SOS in one pass.
        logits = self._run(prefix, self.mask[: p + 1, : p + 1], cache, last=True)[:, -1]
        out[:, 0] = self._pick(logits, temperature, top_k, generator)
        for i in range(1, c.code_length):
            if use_cache:  # 2a. One new position; it may attend to everything cached.
                x = self._code_inputs(out[:, i - 1 : i], i - 1)
                logits = self._run(x, None, cache, last=True)[:, -1]
            else:  # 2b. The reference: recompute the whole sequence.
                x = torch.cat([prefix, self._code_inputs(out[:, :i], 0)], dim=1)
                logits = self._run(x, self.mask[: p + 1 + i, : p + 1 + i], last=True)[:, -1]
            out[:, i] = self._pick(logits, temperature, top_k, generator)
        return out


class TrackRegressor(PretrainedModel):
    """Direct regression of (t n 2) coordinates per view from image + text (the ATM-style baseline)."""

    model_type = "track_regressor"
    config_class = RegressorConfig

    def __init__(self, config: RegressorConfig):
        super().__init__(config)
        c = config
        self.cond = Conditioning(c.cond, c.hidden)
        self.queries = nn.Parameter(torch.randn(c.horizon - 1, c.hidden) * 0.02)
        self.blocks = nn.ModuleList(Block(c.hidden, c.heads, c.dropout) for _ in range(c.layers))
        self.norm = nn.LayerNorm(c.hidden)
        self.head = nn.Linear(c.hidden, c.cond.num_views * c.num_points * 2)

    def lr_scales(self) -> dict[str, float]:
        return self.cond.lr_scales()

    def predict(self, batch: dict, start: torch.Tensor) -> torch.Tensor:
        """(b v n 2) frame-0 points -> (b v t n 2) predicted tracks (offsets from the start, normalised)."""
        c = self.config
        cond = self.cond(batch)
        x = torch.cat([cond, self.queries.expand(cond.shape[0], -1, -1)], dim=1)
        for block in self.blocks:
            x = block(x)
        offsets = rearrange(
            self.head(self.norm(x[:, cond.shape[1] :])), "b s (v n two) -> b v s n two", v=c.cond.num_views, two=2
        )
        return torch.cat([start[:, :, None], start[:, :, None] + offsets.float()], dim=2)

    def forward(self, batch: dict) -> tuple[torch.Tensor, dict]:
        tracks = batch[keys.TRACKS]  # (b v t n 2)
        c = self.config
        check_tracks(tracks, c.cond.num_views, c.horizon, c.num_points)
        pred = self.predict(batch, tracks[:, :, 0])
        loss = F.mse_loss(pred[:, :, 1:], tracks[:, :, 1:])
        return loss, {"mse": loss.detach()}
