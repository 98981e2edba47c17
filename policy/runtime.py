"""The AMPLIFY policy (paper §2.4-2.5): forward model plans motion codes, the inverse model acts.

Shape legend: b - environments, v - views, H W - image size, d - proprio dim, l - codes,
c - chunk steps, a - action dim, t - track frames, n - points.

Observation (one call for all environments)::

    obs = {
        "images":      {camera: (b, H, W, 3) uint8 upright RGB},   # every camera of the bundle
        "proprio":     (b, d) float, raw units (Meta-World: end-effector xyz + gripper, d = 4),
        "instruction": list of b strings,
    }

Action rate: the training data holds every ``frame_stride``-th simulator step (4 in Meta-World,
80 Hz -> 20 Hz) with each action held for those ``frame_stride`` steps
(``amplify_wm.sim.metaworld_env``), so the policy is queried at 20 Hz and each action it returns
is held for ``frame_stride`` simulator steps, exactly as in the data (the bundle records the rate:
``policy.bundle``).

    pol = AmplifyPolicy.from_pretrained("runs/policy/amplify")   # a bundle (policy.bundle)
    pol.reset(n_envs)
    action = pol.select_action(obs)                              # (b, action_dim), once per control step
"""

from __future__ import annotations

import os
from collections import OrderedDict
from pathlib import Path
from typing import Any

import numpy as np
import torch

from amplify_wm.config import build_config
from amplify_wm.errors import InputError
from amplify_wm.pretrained import CheckpointError
from policy.bundle import read_bundle
from policy.ensemble import ChunkExecutor, ExecutionConfig, TemporalEnsembler

# Observation keys.
OBS_IMAGES = "images"
OBS_PROPRIO = "proprio"
OBS_INSTRUCTION = "instruction"


class AmplifyPolicy:
    """Observation dict -> actions, for a batch of environments (see the module docstring).

    ``reset(n_envs)`` before each batch of episodes; ``select_action(obs)`` once per control step
    (20 Hz in Meta-World); ``last_tracks`` holds the tracks decoded from the latest plan,
    ``(b, v, t, n, 2)`` normalised (row, col), or None for behaviour cloning.
    """

    def __init__(
        self,
        inverse,
        desc: dict[str, Any],
        tokenizer=None,
        forward=None,
        text_encoder=None,
        execution: ExecutionConfig | None = None,
        device: str | torch.device = "cpu",
    ):
        self.desc = desc
        self.inverse = inverse.eval().to(device)
        self.tokenizer = tokenizer.eval().to(device) if tokenizer is not None else None
        self.forward = forward.eval().to(device) if forward is not None else None
        self.use_codes = bool(inverse.use_codes)
        if self.use_codes and (self.tokenizer is None or self.forward is None or text_encoder is None):
            raise CheckpointError("an AMPLIFY policy needs a tokenizer, a forward model and a text encoder")
        self.device = torch.device(device)
        self.cameras = list(desc["cameras"])
        self.image_size = tuple(desc["image_size"])
        self.proprio_dim = int(desc["proprio_dim"])
        self.chunk_size = int(inverse.chunk_size)
        self.action_dim = int(inverse.action_dim)
        self.frame_stride = int(desc["frame_stride"])
        self.frame_orientation = desc.get("frame_orientation")  # LIBERO data only (policy.libero_eval)
        self.execution = execution or build_config(ExecutionConfig, desc.get("execution", {}))
        self._text = None
        if text_encoder is not None:
            from amplify_wm.models.encoders import TextEmbeddingCache

            self._text = TextEmbeddingCache(text_encoder)  # in memory: a handful of instructions
        self.executor = self._make_executor()
        self.generator = torch.Generator(device=self.device).manual_seed(self.execution.seed)
        self.last_tracks: np.ndarray | None = None
        self.track_rows: int | None = None  # environments whose plans are decoded into last_tracks (None = all)
        # Decoded tracks by plan: the tracks are a function of the codes alone (the grid is fixed), and
        # consecutive plans often repeat (55 % of consecutive frames of held-out expert episodes).
        self._tracks_of_plan: OrderedDict[bytes, np.ndarray] = OrderedDict()
        self.last_codes: torch.Tensor | None = None
        self.n_envs: int | None = None

    def _make_executor(self):
        if self.execution.mode == "ensemble":
            return TemporalEnsembler(self.chunk_size, self.execution.decay)
        if self.execution.k > self.chunk_size:
            raise InputError(f"execution.k ({self.execution.k}) exceeds the chunk size ({self.chunk_size})")
        return ChunkExecutor(self.execution.k, self.chunk_size)

    @classmethod
    def from_pretrained(
        cls,
        directory: str | os.PathLike,
        execution: ExecutionConfig | None = None,
        device: str | torch.device = "cpu",
        text_encoder=None,
    ) -> AmplifyPolicy:
        """Load a bundle (``save_bundle``), refusing one whose stages do not belong together."""
        from amplify_wm.models.encoders import TextEncoderConfig, make_text_encoder
        from amplify_wm.models.forward import ForwardModel
        from amplify_wm.models.tokenizer import MotionTokenizer
        from policy.inverse import InverseDynamics

        directory = Path(directory)
        desc = read_bundle(directory)
        inverse = InverseDynamics.from_pretrained(directory / "inverse")
        tokenizer = forward = None
        if desc["kind"] == "amplify":
            tokenizer = MotionTokenizer.from_pretrained(directory / "tokenizer")
            forward = ForwardModel.from_pretrained(directory / "forward")
            if text_encoder is None:
                text_encoder = make_text_encoder(build_config(TextEncoderConfig, desc["text"]))
        return cls(inverse, desc, tokenizer, forward, text_encoder, execution, device)

    # ------------------------------------------------------------------ episode control
    def reset(self, n_envs: int | None = None, mask=None) -> None:
        """Start new episodes: all ``n_envs`` environments, or only those where ``mask`` (b,) is true."""
        if mask is None:
            self.executor.reset()
            self.n_envs = n_envs
            self.last_tracks = self.last_codes = None
            self.generator.manual_seed(self.execution.seed)
        else:
            self.executor.reset(mask)

    # ------------------------------------------------------------------ inputs
    def check_obs(self, obs: dict) -> int:
        """Assert the observation layout (module docstring); returns the batch size."""
        for key in (OBS_IMAGES, OBS_PROPRIO):
            if key not in obs:
                raise InputError(
                    f"the observation has no {key!r}; it needs {[OBS_IMAGES, OBS_PROPRIO, OBS_INSTRUCTION]}"
                )
        images = obs[OBS_IMAGES]
        if not isinstance(images, dict):
            raise InputError(f"obs['images'] must be a dict camera -> (b, H, W, 3) uint8, got {type(images).__name__}")
        missing = [c for c in self.cameras if c not in images]
        if missing:
            raise InputError(
                f"the observation has no image from camera(s) {missing}; the policy takes {self.cameras}, "
                f"got {sorted(images)}"
            )
        b = None
        for c in self.cameras:
            img = images[c]
            shape = tuple(img.shape)
            if len(shape) != 4 or shape[1:] != (*self.image_size, 3) or str(img.dtype).split(".")[-1] != "uint8":
                raise InputError(
                    f"obs['images'][{c!r}] must be (b, {self.image_size[0]}, {self.image_size[1]}, 3) "
                    f"uint8, got {shape} {img.dtype}"
                )
            if b is not None and shape[0] != b:
                raise InputError(f"obs['images'] cameras disagree on the batch size ({b} vs {shape[0]} for {c!r})")
            b = shape[0]
        proprio = obs[OBS_PROPRIO]
        if tuple(proprio.shape) != (b, self.proprio_dim):
            raise InputError(f"obs['proprio'] must be ({b}, {self.proprio_dim}), got {tuple(proprio.shape)}")
        if not np.isfinite(np.asarray(proprio, dtype=np.float64)).all():
            raise InputError("obs['proprio'] holds NaN/inf values")
        if self.use_codes:
            instr = obs.get(OBS_INSTRUCTION)
            if not isinstance(instr, (list, tuple)) or len(instr) != b:
                got = len(instr) if isinstance(instr, (list, tuple)) else type(instr).__name__
                raise InputError(f"obs['instruction'] must be a list of {b} strings, got {got}")
        if self.n_envs is not None and b != self.n_envs:
            raise InputError(f"the observation holds {b} environments, reset() was for {self.n_envs}")
        return b

    def _images(self, obs: dict) -> torch.Tensor:
        arr = np.stack([np.asarray(obs[OBS_IMAGES][c]) for c in self.cameras], axis=1)  # (b v H W 3)
        return torch.from_numpy(np.ascontiguousarray(arr)).to(self.device)

    # ------------------------------------------------------------------ inference
    @torch.no_grad()
    def plan(self, obs: dict, images: torch.Tensor | None = None) -> torch.Tensor:
        """(b l) motion codes from the forward model; the first ``track_rows`` plans (all when None)
        are also decoded into ``last_tracks``."""
        from amplify_wm.data import keys
        from amplify_wm.models.forward import TEXT_EMB

        images = self._images(obs) if images is None else images  # (b v H W 3)
        text = self._text.get(list(obs[OBS_INSTRUCTION])).to(self.device)  # (b e)
        e = self.execution
        codes = self.forward.generate(
            {keys.IMAGES: images, TEXT_EMB: text}, temperature=e.temperature, top_k=e.top_k, generator=self.generator
        )
        # Tracks only for the rows someone draws (the inverse model reads codes, never tracks):
        # decoding is ~17 % of a paper-size control step (benchmarks/bench_policy.py).
        rows = codes.shape[0] if self.track_rows is None else min(self.track_rows, codes.shape[0])
        self.last_tracks = self._decode_tracks(codes[:rows], images.shape[1]) if rows else None
        self.last_codes = codes
        return codes

    TRACK_CACHE_PLANS = 1024  # decoded plans kept (each v x 16 x 400 x 2 float32: 51 KB per view)

    def _decode_tracks(self, codes: torch.Tensor, views: int) -> np.ndarray:
        """(r l) plans -> (r v t n 2) tracks, decoding only the plans not decoded before."""
        from amplify_wm.tracks.grid import grid_points

        memo = self._tracks_of_plan
        plan_keys = [row.tobytes() for row in codes.cpu().numpy()]
        new: dict[bytes, int] = {}  # each plan not decoded before -> its first row
        for i, k in enumerate(plan_keys):
            if k not in memo:
                new.setdefault(k, i)
        if new:
            n = self.tokenizer.config.num_points
            start = torch.from_numpy(grid_points(int(round(n**0.5)))).to(self.device)  # (n 2)
            start = start[None, None].expand(len(new), views, -1, -1)  # (new v n 2)
            rows = torch.tensor(list(new.values()), device=codes.device)
            for k, tracks in zip(new, self.tokenizer.decode(codes[rows], start).float().cpu().numpy()):
                memo[k] = tracks
        for k in plan_keys:
            memo.move_to_end(k)
        out = np.stack([memo[k] for k in plan_keys])
        while len(memo) > self.TRACK_CACHE_PLANS:
            memo.popitem(last=False)
        return out

    @torch.no_grad()
    def predict_action_chunk(self, obs: dict) -> torch.Tensor:
        """(b, chunk, action_dim) raw-unit actions for every environment of ``obs``."""
        self.check_obs(obs)
        images = self._images(obs)  # (b v H W 3)
        batch = {
            "images": images,
            "proprio": torch.as_tensor(np.asarray(obs[OBS_PROPRIO], dtype=np.float32), device=self.device),
        }
        if self.use_codes:
            batch["codes"] = self.plan(obs, images)
        chunk = self.inverse.predict(batch, generator=self.generator)
        if tuple(chunk.shape) != (images.shape[0], self.chunk_size, self.action_dim):
            raise RuntimeError(
                f"the inverse model returned {tuple(chunk.shape)}, expected "
                f"({images.shape[0]}, {self.chunk_size}, {self.action_dim})"
            )
        return chunk

    @torch.no_grad()
    def select_action(self, obs: dict) -> torch.Tensor:
        """(b, action_dim): this control step's action (ensembled, or the next of the current chunk)."""
        b = self.check_obs(obs)
        if self.n_envs is None:
            self.n_envs = b
        need = self.executor.needs_chunk(b)
        chunk = self.predict_action_chunk(obs) if bool(need.any()) else None
        return self.executor.update(chunk)
