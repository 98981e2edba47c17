"""Pretrained models: ``save_pretrained`` / ``from_pretrained``, what identifies a model, and loading it.

A model directory is ``config.json`` + ``model.safetensors``. ``config.json`` records the model
type, a format version and the constructor config, so a directory names what it holds; loading
checks all three and never unpickles anything (safetensors only). A model opts in by subclassing
``PretrainedModel`` and setting ``model_type`` and ``config_class`` (a dataclass).

Around it, what every command and the pipelines share:

- ``resolve_model_dir``: a model directory from a run folder, its ``model/`` or the directory itself;
- ``fingerprint``: a model's identity (its weights and config), recorded by the models built on it;
- ``load_model``: a model of an expected type from any of those paths;
- ``load_checked``: the same, checked against the fingerprint that a model built on it recorded
  (``amplify_wm.models.tokenizer.load_tokenizer`` for the tokenizer);
- ``bind_tokenizer``: a model config given a tokenizer's vocabulary, path and fingerprint;
- ``cache_key``: the key of a cache built from a description and (optionally) a model's weights.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, ClassVar, TypeVar

import torch
from safetensors.torch import load_file, save_file
from torch import nn

from amplify_wm.config import ConfigError, build_config, derive_field, to_dict
from amplify_wm.errors import UserError

MODEL_FORMAT_VERSION = 1
CONFIG_NAME = "config.json"
WEIGHTS_NAME = "model.safetensors"

M = TypeVar("M", bound="PretrainedModel")
_REGISTRY: dict[str, type[PretrainedModel]] = {}


class CheckpointError(UserError, ValueError):
    """A checkpoint that is missing, of another model, of another version, or does not fit."""


def read_model_config(directory: str | os.PathLike) -> dict[str, Any]:
    """The parsed ``config.json`` of a model directory, with a clear error if it is not one."""
    directory = Path(directory)
    path = directory / CONFIG_NAME
    if not path.is_file():
        hint = (
            " (a training checkpoint? pass its model/ folder)" if (directory / "model" / CONFIG_NAME).is_file() else ""
        )
        raise CheckpointError(f"{directory} is not a model directory: no {CONFIG_NAME}{hint}")
    try:
        meta = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise CheckpointError(f"{path} is not valid JSON: {err}") from err
    for key in ("model_type", "format_version", "config"):
        if key not in meta:
            raise CheckpointError(f"{path} has no '{key}': not an amplify-wm model directory")
    if meta["format_version"] > MODEL_FORMAT_VERSION:
        raise CheckpointError(
            f"{path} has format version {meta['format_version']}, newer than this amplify-wm "
            f"({MODEL_FORMAT_VERSION}); upgrade amplify-wm"
        )
    return meta


def load_pretrained(directory: str | os.PathLike, **kwargs) -> PretrainedModel:
    """Load any registered model type from its directory."""
    meta = read_model_config(directory)
    cls = _REGISTRY.get(meta["model_type"])
    if cls is None:
        raise CheckpointError(f"{directory}: unknown model type {meta['model_type']!r}; known: {sorted(_REGISTRY)}")
    return cls.from_pretrained(directory, **kwargs)


def atomic_dir(final: Path):
    """A fresh temporary folder next to ``final``; ``commit(tmp)`` swaps it into place."""
    final.parent.mkdir(parents=True, exist_ok=True)
    return Path(tempfile.mkdtemp(dir=final.parent, prefix=f".{final.name}.", suffix=".partial"))


def commit_dir(tmp: Path, final: Path) -> None:
    """Replace ``final`` by ``tmp`` (an old ``final`` is moved away first, then deleted)."""
    os.chmod(tmp, 0o755)  # mkdtemp creates 0700
    old = None
    if final.exists():
        old = final.with_name(f".{final.name}.old")
        shutil.rmtree(old, ignore_errors=True)
        os.replace(final, old)
    os.replace(tmp, final)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


class PretrainedModel(nn.Module):
    """Base of every trainable model: holds ``self.config`` and reads/writes model directories."""

    model_type: ClassVar[str]
    config_class: ClassVar[type]

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "model_type" in cls.__dict__:
            _REGISTRY[cls.model_type] = cls

    def __init__(self, config):
        super().__init__()
        if not isinstance(config, self.config_class):
            raise TypeError(f"{type(self).__name__} needs a {self.config_class.__name__}, got {type(config).__name__}")
        self.config = config

    def save_pretrained(
        self,
        directory: str | os.PathLike,
        state_dict: dict[str, torch.Tensor] | None = None,
        extra: dict[str, Any] | None = None,
    ) -> Path:
        """Write ``config.json`` + ``model.safetensors`` atomically (a temporary folder, then rename)."""
        directory = Path(directory)
        state_dict = self.state_dict() if state_dict is None else state_dict
        tmp = atomic_dir(directory)
        try:
            tensors = {k: v.detach().contiguous().cpu() for k, v in state_dict.items()}
            # One metadata key: safetensors writes its metadata map in a random order per process, so with
            # two keys the same weights could give two different files (and two fingerprints).
            save_file(tensors, tmp / WEIGHTS_NAME, metadata={"format": "pt"})
            meta = {
                "model_type": self.model_type,
                "format_version": MODEL_FORMAT_VERSION,
                "config": to_dict(self.config),
                **(extra or {}),
            }
            (tmp / CONFIG_NAME).write_text(json.dumps(meta, indent=2))
            for p in tmp.iterdir():
                os.chmod(p, 0o644)
            commit_dir(tmp, directory)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return directory

    @classmethod
    def upgrade_config(cls, config: dict[str, Any]) -> dict[str, Any]:
        """A saved config from an older version, with the fields added since set to what it was built with."""
        return config

    @classmethod
    def from_pretrained(cls: type[M], directory: str | os.PathLike, map_location: str | torch.device = "cpu") -> M:
        directory = Path(directory)
        meta = read_model_config(directory)
        if meta["model_type"] != cls.model_type:
            raise CheckpointError(f"{directory} holds a {meta['model_type']!r} model, not a {cls.model_type!r} model")
        try:
            config = build_config(cls.config_class, cls.upgrade_config(dict(meta["config"])))
        except (ConfigError, ValueError, TypeError) as err:
            raise CheckpointError(f"{directory}/{CONFIG_NAME}: config does not fit this version: {err}") from err
        from amplify_wm.models.encoders import loading_checkpoint

        with loading_checkpoint():  # the saved weights replace any pretrained initialisation
            model = cls(config)
        weights = directory / WEIGHTS_NAME
        if not weights.is_file():
            raise CheckpointError(f"{directory}: no {WEIGHTS_NAME}")
        try:
            state = load_file(weights, device=str(map_location))
        except Exception as err:  # safetensors raises its own error types for corrupt files
            raise CheckpointError(f"{weights}: cannot read ({err})") from err
        load_state(model, state, str(weights))
        return model.to(map_location).eval()  # like transformers / diffusers: ready for inference


def load_state(model: nn.Module, state: dict[str, torch.Tensor], where: str) -> None:
    """``load_state_dict(strict=True)`` with one error naming what is missing, extra or misshapen."""
    own = model.state_dict()
    missing = sorted(set(own) - set(state))
    extra = sorted(set(state) - set(own))
    shapes = [
        f"{k}: {tuple(state[k].shape)} vs {tuple(own[k].shape)}"
        for k in own
        if k in state and state[k].shape != own[k].shape
    ]
    if missing or extra or shapes:
        raise CheckpointError(
            f"{where} does not fit {type(model).__name__}: "
            + "; ".join(
                part
                for part in (
                    f"missing {missing[:5]}{'...' if len(missing) > 5 else ''}" if missing else "",
                    f"unexpected {extra[:5]}{'...' if len(extra) > 5 else ''}" if extra else "",
                    f"shape mismatch {shapes[:5]}" if shapes else "",
                )
                if part
            )
        )
    model.load_state_dict(state, strict=True)


def config_diff(a: Any, b: Any) -> list[str]:
    """Dotted keys whose values differ between two configs (dataclasses or dicts)."""
    da, db = (to_dict(x) if not isinstance(x, dict) else x for x in (a, b))
    out = []

    def walk(x, y, prefix):
        for k in sorted(set(x) | set(y)):
            vx, vy = x.get(k, "<absent>"), y.get(k, "<absent>")
            if isinstance(vx, dict) and isinstance(vy, dict):
                walk(vx, vy, f"{prefix}{k}.")
            elif vx != vy:
                out.append(f"{prefix}{k}: {vx!r} != {vy!r}")

    walk(da, db, "")
    return out


def resolve_model_dir(path: str | Path) -> Path:
    """A model directory from a model dir, a run folder (its model/) or a checkpoint folder."""
    path = Path(path)
    for cand in (path, path / "model"):
        if (cand / CONFIG_NAME).is_file():
            return cand
    if not path.exists():
        raise CheckpointError(f"checkpoint not found: {path}")
    raise CheckpointError(f"{path} holds no model (no {CONFIG_NAME} in it or in {path / 'model'})")


def fingerprint(model_dir: str | Path) -> str:
    """sha256 of a model directory's weights and config (first 16 hex digits)."""
    model_dir = Path(model_dir)
    h = hashlib.sha256()
    h.update(json.dumps(read_model_config(model_dir)["config"], sort_keys=True).encode())
    with open(model_dir / WEIGHTS_NAME, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()[:16]


def load_model(path: str | Path, cls: type[M]) -> tuple[M, dict[str, Any], Path]:
    """The ``cls`` model at ``path`` (a run folder or a model directory), in eval mode, with its saved
    ``config.json`` and its directory; another model type is a ``CheckpointError`` naming both."""
    model_dir = resolve_model_dir(path)
    return cls.from_pretrained(model_dir).eval(), read_model_config(model_dir), model_dir


def load_checked(
    path: str | Path,
    cls: type[M],
    expect_fingerprint: str | None = None,
    what: str | None = None,
    why: str = "what it gives would mean something else",
) -> tuple[M, str]:
    """The ``cls`` model at ``path`` and its fingerprint. With ``expect_fingerprint`` (what a model built
    on this one recorded), another model is an error, saying ``why``. ``what`` names the model in
    errors (default its type)."""
    model_dir = resolve_model_dir(path)
    meta = read_model_config(model_dir)
    what = what or repr(cls.model_type)
    if meta["model_type"] != cls.model_type:
        raise CheckpointError(f"{model_dir} holds a {meta['model_type']!r} model, not a {what}")
    fp = fingerprint(model_dir)
    if expect_fingerprint and fp != expect_fingerprint:
        raise CheckpointError(
            f"the {what} at {model_dir} (fingerprint {fp}) is not the one this model was trained on "
            f"({expect_fingerprint}): {why}"
        )
    return cls.from_pretrained(model_dir).eval(), fp


def bind_tokenizer(model_cfg, tokenizer, fp: str, path: str | Path, views: int, horizon: int):
    """``model_cfg`` for codes of ``tokenizer`` (loaded from ``path``, fingerprint ``fp``): its codebook
    size, code length and code width derived (a config that sets one otherwise is an error), its path
    and fingerprint recorded. The data's ``views`` per sample and track ``horizon`` must be the
    tokenizer's."""
    tcfg = tokenizer.config
    if views != tcfg.num_views or horizon != tcfg.horizon:
        raise CheckpointError(
            f"the tokenizer at {path} takes {tcfg.num_views} views x {tcfg.horizon} "
            f"steps; the data gives {views} x {horizon}"
        )
    m = derive_field(model_cfg, "codebook_size", tokenizer.codebook_size, "model")
    m = derive_field(m, "code_length", tcfg.codes, "model")
    m = derive_field(m, "code_dim", tcfg.hidden, "model")
    return dataclasses.replace(m, tokenizer_path=str(resolve_model_dir(path)), tokenizer_fingerprint=fp)


def cache_key(what: dict, state: dict[str, torch.Tensor] | None = None) -> str:
    """16 hex digits of sha256 over a JSON description and (optionally) a model's weights."""
    h = hashlib.sha256(json.dumps(what, sort_keys=True, default=str).encode())
    for name in sorted(state or {}):  # the weights, so another init or another training is another cache
        h.update(state[name].detach().cpu().numpy().tobytes())
    return h.hexdigest()[:16]
