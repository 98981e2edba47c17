"""Instruction token states for the video branch: every token of the frozen text encoder, cached.

Shape legend: b - instructions, l - tokens (at most ``max_length``), e - text width.

The forward model reads one vector per instruction (``amplify_wm.models.encoders.TextEncoder``); the
video model's Perceiver resampler reads every token state (T5's or the offline MiniLM's last
hidden states, paper §3.3 / AVDC). The same frozen encoder, loaded from local files only, gives
both: ``TextTokenEncoder`` reuses its loading and checks and keeps the whole token sequence.

``TextTokenCache`` keeps each distinct instruction's (l e) states in one safetensors file per
encoder signature (keys = sha256 of the text), rewritten atomically when entries are added.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import torch

from amplify_wm.config import atomic_path
from amplify_wm.models.encoders import TextEncoder, TextEncoderConfig, check_texts

TOKEN_CACHE_FORMAT = "amplify-wm-text-tokens"
TOKEN_CACHE_VERSION = "1"


class TextTokenEncoder(TextEncoder):
    """The frozen text encoder, returning each instruction's token states instead of one vector."""

    @property
    def signature(self) -> str:
        return "tokens|" + super().signature

    def encode_tokens(self, texts: list[str]) -> list[torch.Tensor]:
        """b instructions -> b tensors (l_i e) float32 on CPU, the real (unpadded) tokens of each."""
        check_texts(texts)
        out = []
        for text in texts:  # one at a time: no padding enters any state
            batch = self.tokenizer([text], truncation=True, max_length=self.cfg.max_length, return_tensors="pt")
            with torch.no_grad():
                hidden = self.model(
                    input_ids=batch["input_ids"].to(self.device), attention_mask=batch["attention_mask"].to(self.device)
                ).last_hidden_state
            out.append(hidden[0].float().cpu().clone())  # (l e)
        return out


def _key(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


class TextTokenCache:
    """Instruction -> (l e) token states, each distinct instruction encoded once (safetensors on disk)."""

    def __init__(self, cfg: TextEncoderConfig, cache_dir: str | os.PathLike):
        self.cfg = cfg
        self._encoder: TextTokenEncoder | None = None
        self.encoder  # load now: the signature (and so the file) depends on the resolved weights
        name = hashlib.sha256(self.encoder.signature.encode()).hexdigest()[:16]
        self.path = Path(cache_dir) / f"text_tokens_{name}.safetensors"
        self._rows: dict[str, torch.Tensor] = self._read() if self.path.is_file() else {}

    @property
    def encoder(self) -> TextTokenEncoder:
        if self._encoder is None:
            self._encoder = TextTokenEncoder(self.cfg)
        return self._encoder

    @property
    def dim(self) -> int:
        return self.encoder.dim

    def get(self, texts: list[str]) -> dict[str, torch.Tensor]:
        """{instruction: (l e) float32} for the distinct ``texts``, encoding only the new ones."""
        check_texts(texts)
        distinct = list(dict.fromkeys(texts))
        missing = [t for t in distinct if _key(t) not in self._rows]
        if missing:
            for text, states in zip(missing, self.encoder.encode_tokens(missing)):
                self._rows[_key(text)] = states
            self._write()
        return {t: self._rows[_key(t)] for t in distinct}

    def _read(self) -> dict[str, torch.Tensor]:
        from safetensors import safe_open

        with safe_open(str(self.path), framework="pt", device="cpu") as f:
            meta = f.metadata() or {}
            if meta.get("format") != TOKEN_CACHE_FORMAT or meta.get("version") != TOKEN_CACHE_VERSION:
                raise ValueError(
                    f"{self.path} is not a version-{TOKEN_CACHE_VERSION} text-token cache (metadata {meta})"
                )
            if meta.get("signature") != self.encoder.signature:
                raise ValueError(
                    f"text-token cache {self.path} was written by {meta.get('signature')!r}, not "
                    f"{self.encoder.signature!r}; delete it or use another cache_dir"
                )
            return {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118

    def _write(self) -> None:
        from safetensors.torch import save_file

        meta = {"format": TOKEN_CACHE_FORMAT, "version": TOKEN_CACHE_VERSION, "signature": self.encoder.signature}
        with atomic_path(self.path) as tmp:
            save_file(self._rows, tmp, metadata=meta)
