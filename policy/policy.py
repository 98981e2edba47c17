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
is held for ``frame_stride`` simulator steps, exactly as in the data. ``bundle.json`` records
``frame_stride``, the simulator's rate ``sim_hz`` (Meta-World 80; LIBERO 20, one frame per control
step: ``--frame_stride 1 --sim_hz 20``) and ``control_hz`` = ``sim_hz / frame_stride``.

Bundle directory (``save_bundle``, ``amplify-wm bundle policy``)::

    bundle.json      format, versions, cameras, image size, chunk, action rate, text encoder,
                     execution defaults, and each stage's fingerprint and tokenizer
    tokenizer/       MotionTokenizer model dir      (absent for behaviour cloning)
    forward/         ForwardModel model dir         (absent for behaviour cloning)
    inverse/         InverseDynamics model dir (action / proprio normalisation inside)

Stages belong together when the forward model and the inverse model were trained on the codes of
the bundled tokenizer (weight fingerprints), and all stages see the same cameras and image size.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import shutil
from collections import OrderedDict
from importlib import metadata
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch

from amplify_wm.config import build_config, atomic_write_text, to_dict
from amplify_wm.errors import InputError
from amplify_wm.pretrained import CheckpointError, atomic_dir, commit_dir, read_model_config
from policy.ensemble import ChunkExecutor, TemporalEnsembler

log = logging.getLogger(__name__)

BUNDLE_FORMAT = "amplify-policy-bundle"
BUNDLE_VERSION = 1
BUNDLE_JSON = "bundle.json"
STAGES = ("tokenizer", "forward", "inverse")
SIM_HZ = 80.0  # Meta-World's simulator rate (amplify_wm.sim.metaworld_env.CONTROL_HZ_SIM)

# Observation keys.
OBS_IMAGES = "images"
OBS_PROPRIO = "proprio"
OBS_INSTRUCTION = "instruction"


@dataclasses.dataclass
class ExecutionConfig:
    """How predicted chunks become actions, and how the forward model plans."""

    # ensemble = ACT temporal ensembling, a new chunk every step (the paper's and the reference's);
    # chunk = execute the first `k` actions of each chunk open-loop.
    mode: Literal["ensemble", "chunk"] = "ensemble"
    decay: float = 0.01  # ensembling weight exp(-decay * i), i = 0 the oldest prediction (ACT)
    k: int = 8  # actions executed per chunk in `chunk` mode
    temperature: float = 0.0  # forward model plan: 0 = greedy (the paper's setting)
    top_k: int | None = None
    seed: int = 0  # generator for sampled plans and sampling heads

    def __post_init__(self):
        if self.mode not in ("ensemble", "chunk"):
            raise ValueError(f"execution mode must be 'ensemble' or 'chunk', got {self.mode!r}")
        if not self.decay >= 0:
            raise ValueError(f"decay must be >= 0, got {self.decay}")
        if self.k < 1:
            raise ValueError(f"k must be >= 1, got {self.k}")
        if self.temperature < 0:
            raise ValueError(f"temperature must be >= 0, got {self.temperature}")


# ---------------------------------------------------------------------- what each stage records
def _versions() -> dict[str, str]:
    out = {}
    for pkg in ("amplify-wm", "torch", "mujoco", "metaworld"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "absent"
    return out


def _cameras(data: dict, num_views: int, where: str) -> list[str]:
    """The camera names a model sees, from the data config it recorded. With ``view_samples`` each
    camera was its own one-view sample: the model takes one view, named by the first camera."""
    views = [str(c) for c in data.get("views") or []]
    if not views:
        raise CheckpointError(f"the {where} model's config.json records no data views: its cameras are unknown")
    cams = views[:1] if data.get("view_samples") else views
    if len(cams) != num_views:
        raise CheckpointError(f"the {where} model takes {num_views} view(s) but its data had cameras {cams}")
    return cams


def inverse_requirements(meta: dict[str, Any]) -> dict[str, Any]:
    """What an inverse model's ``config.json`` says it needs: cameras, image size, chunk, dims, codes,
    the tokenizer whose codes it read and the forward model whose plans it was fine-tuned on."""
    cfg = meta["config"]
    vision = cfg["vision"]
    need = {"cameras": _cameras(meta.get("data") or {}, int(vision["num_views"]), "inverse"),
            "trained_cameras": list((meta.get("data") or {}).get("views") or []),
            "image_size": [int(x) for x in vision["image_size"]]}  # fmt: skip
    for key in ("chunk_size", "action_dim", "proprio_dim", "use_codes", "code_length", "codebook_size"):
        need[key] = cfg[key]
    need["tokenizer_fingerprint"] = cfg.get("tokenizer_fingerprint") or None
    need["forward_fingerprint"] = cfg.get("forward_fingerprint") or None
    if need["use_codes"] and not need["tokenizer_fingerprint"]:
        raise CheckpointError("the inverse model takes motion codes but records no tokenizer_fingerprint: "
                              "it cannot be checked against a tokenizer")  # fmt: skip
    return need


def forward_requirements(meta: dict[str, Any]) -> dict[str, Any]:
    cfg = meta["config"]
    data = meta.get("data") or {}
    if "text" not in meta:
        raise CheckpointError("the forward model's config.json records no text encoder ('text')")
    return {"cameras": _cameras(data, int(cfg["cond"]["num_views"]), "forward"),
            "num_views": int(cfg["cond"]["num_views"]), "image_size": [int(x) for x in cfg["cond"]["image_size"]],
            "code_length": int(cfg["code_length"]), "codebook_size": int(cfg["codebook_size"]),
            "tokenizer_fingerprint": cfg.get("tokenizer_fingerprint") or None, "text": meta["text"]}  # fmt: skip


def _stage_dir(path: str | os.PathLike, name: str) -> Path:
    from amplify_wm.pretrained import resolve_model_dir

    try:
        return resolve_model_dir(path)
    except CheckpointError as err:
        raise CheckpointError(f"{name}: {err}") from err


def _check_type(meta: dict, expected: str, where: Path) -> None:
    if meta["model_type"] != expected:
        raise CheckpointError(f"{where} holds a {meta['model_type']!r} model, expected a {expected!r} model")


def describe_bundle(tokenizer_dir: Path | None, forward_dir: Path | None, inverse_dir: Path,
                    frame_stride: int = 4, sim_hz: float = SIM_HZ) -> dict[str, Any]:  # fmt: skip
    """``bundle.json`` for these stage directories; a ``CheckpointError`` when they do not belong together."""
    from amplify_wm.pretrained import fingerprint

    # 1. The inverse model fixes cameras, image size, chunk and whether codes are needed.
    inv_meta = read_model_config(inverse_dir)
    _check_type(inv_meta, "inverse", inverse_dir)
    inv = inverse_requirements(inv_meta)
    stages = {"inverse": {"fingerprint": fingerprint(inverse_dir)}}
    problems = []
    text = None
    tok_fp = None
    if inv["use_codes"]:
        # 2. AMPLIFY: the tokenizer and the forward model must be there and match the inverse model.
        if tokenizer_dir is None or forward_dir is None:
            raise CheckpointError(f"the inverse model at {inverse_dir} takes motion codes: the bundle needs a "
                                  "tokenizer and a forward model (missing: "
                                  f"{[n for n, d in (('tokenizer', tokenizer_dir), ('forward', forward_dir)) if d is None]})")  # fmt: skip
        tok_meta, fwd_meta = read_model_config(tokenizer_dir), read_model_config(forward_dir)
        _check_type(tok_meta, "tokenizer", tokenizer_dir)
        _check_type(fwd_meta, "forward", forward_dir)
        fwd = forward_requirements(fwd_meta)
        tok_fp = fingerprint(tokenizer_dir)
        stages["tokenizer"] = {"fingerprint": tok_fp}
        stages["forward"] = {"fingerprint": fingerprint(forward_dir), "tokenizer_fingerprint": fwd["tokenizer_fingerprint"]}
        stages["inverse"]["tokenizer_fingerprint"] = inv["tokenizer_fingerprint"]
        if fwd["tokenizer_fingerprint"] != tok_fp:
            problems.append(f"the forward model was trained on the codes of tokenizer {fwd['tokenizer_fingerprint']}, "
                            f"the bundled tokenizer is {tok_fp}")  # fmt: skip
        if inv["tokenizer_fingerprint"] != tok_fp:
            problems.append(f"the inverse model was trained with tokenizer {inv['tokenizer_fingerprint']}, "
                            f"the bundled tokenizer is {tok_fp}")  # fmt: skip
        tcfg = tok_meta["config"]
        tok_codes = tcfg.get("code_length") or (int(tcfg["horizon"]) - 1)
        if fwd["code_length"] != tok_codes:
            problems.append(f"forward model code_length {fwd['code_length']} vs tokenizer {tok_codes}")
        fwd_fp = stages["forward"]["fingerprint"]
        if inv["forward_fingerprint"] and inv["forward_fingerprint"] != fwd_fp:
            problems.append(f"the inverse model was fine-tuned on the plans of forward model {inv['forward_fingerprint']}, "
                            f"the bundled forward model is {fwd_fp}")  # fmt: skip
        if int(inv["code_length"]) != fwd["code_length"] or int(inv["codebook_size"]) != fwd["codebook_size"]:
            problems.append(f"inverse model codes ({inv['code_length']} of {inv['codebook_size']}) vs forward model "
                            f"({fwd['code_length']} of {fwd['codebook_size']})")  # fmt: skip
        if fwd["image_size"] != inv["image_size"]:
            problems.append(f"forward image_size {fwd['image_size']} vs inverse image_size {inv['image_size']}")
        if fwd["num_views"] != len(inv["cameras"]):
            problems.append(f"forward model takes {fwd['num_views']} view(s), inverse cameras {inv['cameras']}")
        elif fwd["cameras"] != inv["cameras"]:
            problems.append(f"forward cameras {fwd['cameras']} vs inverse cameras {inv['cameras']}")
        if list(tcfg.get("image_size", inv["image_size"])) != inv["image_size"]:
            problems.append(f"tokenizer image_size {tcfg['image_size']} vs inverse image_size {inv['image_size']}")
        text = fwd["text"]
    elif tokenizer_dir is not None or forward_dir is not None:
        problems.append("the inverse model takes no motion codes (behaviour cloning): bundle it without "
                        "--tokenizer and --forward")  # fmt: skip
    # LIBERO: how the stages turned the upside-down frames upright in training (recorded by the stages).
    orientation = inv_meta.get("frame_orientation")
    if inv["use_codes"] and fwd_meta.get("frame_orientation") != orientation:
        problems.append(f"forward model frames turned {fwd_meta.get('frame_orientation')!r}, inverse model frames "
                        f"{orientation!r} (data.orientation)")  # fmt: skip
    if problems:
        raise CheckpointError("these stages do not belong together: " + "; ".join(problems))
    if frame_stride < 1 or not sim_hz > 0:
        raise CheckpointError(f"need frame_stride >= 1 and sim_hz > 0, got {frame_stride}, {sim_hz}")
    return {
        "format": BUNDLE_FORMAT,
        "bundle_version": BUNDLE_VERSION,
        "versions": _versions(),
        "kind": "amplify" if inv["use_codes"] else "bc",
        "cameras": inv["cameras"],  # the names the observation's images go by
        "trained_cameras": inv["trained_cameras"],
        "image_size": inv["image_size"],
        "chunk_size": int(inv["chunk_size"]),
        "action_dim": int(inv["action_dim"]),
        "proprio_dim": int(inv["proprio_dim"]),
        "frame_stride": int(frame_stride),  # each action is held this many simulator steps
        "sim_hz": float(sim_hz),  # simulator steps per second of the data
        "frame_orientation": orientation,  # LIBERO: rotate180 | flip_vertical | none; null = not LIBERO data
        "control_hz": sim_hz / frame_stride,
        "text": text,
        "tokenizer_fingerprint": tok_fp,
        "stages": stages,
        "execution": to_dict(ExecutionConfig()),
    }


def save_bundle(out_dir: str | os.PathLike, tokenizer_dir: str | os.PathLike | None,
                forward_dir: str | os.PathLike | None, inverse_dir: str | os.PathLike,
                frame_stride: int = 4, execution: ExecutionConfig | None = None, sim_hz: float = SIM_HZ) -> Path:  # fmt: skip
    """Assemble a policy bundle atomically: check the stages belong together, copy them, write
    ``bundle.json``; ``out_dir`` appears complete or not at all. Run folders or model dirs."""
    out = Path(out_dir)
    inv = _stage_dir(inverse_dir, "inverse")
    tok = _stage_dir(tokenizer_dir, "tokenizer") if tokenizer_dir else None
    fwd = _stage_dir(forward_dir, "forward") if forward_dir else None
    desc = describe_bundle(tok, fwd, inv, frame_stride, sim_hz)
    if execution is not None:
        desc["execution"] = to_dict(execution)
    tmp = atomic_dir(out)
    try:
        for name, src in (("tokenizer", tok), ("forward", fwd), ("inverse", inv)):
            if src is not None:
                shutil.copytree(src, tmp / name, ignore=shutil.ignore_patterns(".*"))
        atomic_write_text(tmp / BUNDLE_JSON, json.dumps(desc, indent=2))
        read_bundle(tmp)  # the copies are what gets loaded: check them once more before committing
        commit_dir(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    log.info("policy bundle (%s) written to %s", desc["kind"], out)
    return out


def read_bundle(directory: str | os.PathLike) -> dict[str, Any]:
    """The checked ``bundle.json`` of a bundle: stages present, fingerprints unchanged since assembly."""
    from amplify_wm.pretrained import fingerprint

    directory = Path(directory)
    path = directory / BUNDLE_JSON
    if not path.is_file():
        hint = " (a single model? assemble a bundle with `amplify-wm bundle policy`)" if (directory / "config.json").is_file() else ""
        raise CheckpointError(f"{directory} is not a policy bundle: no {BUNDLE_JSON}{hint}")
    try:
        desc = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise CheckpointError(f"{path} is not valid JSON: {err}") from err
    if desc.get("format") != BUNDLE_FORMAT:
        raise CheckpointError(f"{path} is not a policy bundle (format {desc.get('format')!r})")
    if int(desc.get("bundle_version", 0)) > BUNDLE_VERSION:
        raise CheckpointError(f"{path} has bundle version {desc['bundle_version']}, newer than this amplify-wm "
                              f"({BUNDLE_VERSION}); upgrade amplify-wm")  # fmt: skip
    needed = ("inverse",) if desc.get("kind") == "bc" else STAGES
    missing = [s for s in needed if not (directory / s / "config.json").is_file()]
    if missing:
        raise CheckpointError(f"policy bundle {directory} is missing stage(s) {missing}")
    for name in needed:
        recorded = desc["stages"].get(name, {}).get("fingerprint")
        actual = fingerprint(directory / name)
        if recorded != actual:
            raise CheckpointError(f"policy bundle {directory}: stage {name!r} was replaced after the bundle was "
                                  f"assembled (fingerprint {actual}, bundle.json says {recorded}); re-run "
                                  "`amplify-wm bundle policy`")  # fmt: skip
    # The stages in the folder must still belong together (the same checks as at assembly).
    again = describe_bundle(directory / "tokenizer" if "tokenizer" in needed else None,
                            directory / "forward" if "forward" in needed else None, directory / "inverse",
                            int(desc["frame_stride"]))  # fmt: skip
    for key in ("cameras", "image_size", "chunk_size", "action_dim", "proprio_dim", "kind", "tokenizer_fingerprint"):
        if again[key] != desc.get(key):
            raise CheckpointError(f"{path}: {key} is {desc.get(key)!r} but the stages say {again[key]!r}")
    return desc


# ---------------------------------------------------------------------- the policy
class AmplifyPolicy:
    """Observation dict -> actions, for a batch of environments (see the module docstring).

    ``reset(n_envs)`` before each batch of episodes; ``select_action(obs)`` once per control step
    (20 Hz in Meta-World); ``last_tracks`` holds the tracks decoded from the latest plan,
    ``(b, v, t, n, 2)`` normalised (row, col), or None for behaviour cloning.
    """

    def __init__(self, inverse, desc: dict[str, Any], tokenizer=None, forward=None, text_encoder=None,
                 execution: ExecutionConfig | None = None, device: str | torch.device = "cpu"):  # fmt: skip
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
    def from_pretrained(cls, directory: str | os.PathLike, execution: ExecutionConfig | None = None,
                        device: str | torch.device = "cpu", text_encoder=None) -> AmplifyPolicy:  # fmt: skip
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
                raise InputError(f"the observation has no {key!r}; it needs {[OBS_IMAGES, OBS_PROPRIO, OBS_INSTRUCTION]}")
        images = obs[OBS_IMAGES]
        if not isinstance(images, dict):
            raise InputError(f"obs['images'] must be a dict camera -> (b, H, W, 3) uint8, got {type(images).__name__}")
        missing = [c for c in self.cameras if c not in images]
        if missing:
            raise InputError(f"the observation has no image from camera(s) {missing}; the policy takes {self.cameras}, "
                             f"got {sorted(images)}")  # fmt: skip
        b = None
        for c in self.cameras:
            img = images[c]
            shape = tuple(img.shape)
            if len(shape) != 4 or shape[1:] != (*self.image_size, 3) or str(img.dtype).split(".")[-1] != "uint8":
                raise InputError(f"obs['images'][{c!r}] must be (b, {self.image_size[0]}, {self.image_size[1]}, 3) "
                                 f"uint8, got {shape} {img.dtype}")  # fmt: skip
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
        codes = self.forward.generate({keys.IMAGES: images, TEXT_EMB: text}, temperature=e.temperature,
                                      top_k=e.top_k, generator=self.generator)  # fmt: skip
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
        batch = {"images": images,
                 "proprio": torch.as_tensor(np.asarray(obs[OBS_PROPRIO], dtype=np.float32), device=self.device)}  # fmt: skip
        if self.use_codes:
            batch["codes"] = self.plan(obs, images)
        chunk = self.inverse.predict(batch, generator=self.generator)
        if tuple(chunk.shape) != (images.shape[0], self.chunk_size, self.action_dim):
            raise RuntimeError(f"the inverse model returned {tuple(chunk.shape)}, expected "
                               f"({images.shape[0]}, {self.chunk_size}, {self.action_dim})")  # fmt: skip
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


@dataclasses.dataclass
class BundlePolicyConfig:
    """``amplify-wm bundle policy``: assemble one policy directory from trained stages (checked)."""

    inverse: str = ""  # inverse model (run folder or model dir)
    tokenizer: str | None = None  # the tokenizer both were trained with (AMPLIFY; none for BC)
    forward: str | None = None  # forward model (AMPLIFY; none for BC)
    out: str = "runs/policy/bundle"
    frame_stride: int = 4  # simulator steps per action: the data's frame_stride (Meta-World 4 = 20 Hz)
    sim_hz: float = SIM_HZ  # the data's simulator rate (Meta-World 80; LIBERO 20 with frame_stride 1)
    execution: ExecutionConfig = dataclasses.field(default_factory=ExecutionConfig)  # defaults stored in the bundle

    def __post_init__(self):
        if self.frame_stride < 1:
            raise ValueError(f"frame_stride must be >= 1, got {self.frame_stride}")
        if not self.sim_hz > 0:
            raise ValueError(f"sim_hz must be > 0, got {self.sim_hz}")


def bundle_policy(cfg: BundlePolicyConfig) -> dict:
    if not cfg.inverse:  # checked here, not in __post_init__: `--help` builds the default config
        raise InputError("--inverse is required (the inverse model's run folder or model dir)")
    out = save_bundle(cfg.out, cfg.tokenizer, cfg.forward, cfg.inverse, cfg.frame_stride, cfg.execution, cfg.sim_hz)
    desc = json.loads((out / BUNDLE_JSON).read_text())
    return {"out": str(out), "kind": desc["kind"], "cameras": desc["cameras"], "chunk_size": desc["chunk_size"]}
