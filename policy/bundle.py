"""The policy bundle: one directory holding the stages of a policy, checked to belong together.

Bundle directory (``save_bundle``, ``amplify-wm bundle policy``; read by ``read_bundle`` and
``policy.runtime.AmplifyPolicy.from_pretrained``)::

    bundle.json      format, versions, cameras, image size, chunk, action rate, text encoder,
                     execution defaults, and each stage's fingerprint and tokenizer
    tokenizer/       MotionTokenizer model dir      (absent for behaviour cloning)
    forward/         ForwardModel model dir         (absent for behaviour cloning)
    inverse/         InverseDynamics model dir (action / proprio normalisation inside)

Stages belong together when the forward model and the inverse model were trained on the codes of
the bundled tokenizer (weight fingerprints), and all stages see the same cameras and image size.

Action rate: ``bundle.json`` records the data's ``frame_stride`` (simulator steps each action is
held: 4 in Meta-World, 80 Hz -> 20 Hz), the simulator's rate ``sim_hz`` (Meta-World 80; LIBERO 20,
one frame per control step: ``--frame_stride 1 --sim_hz 20``) and ``control_hz`` =
``sim_hz / frame_stride``.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
from importlib import metadata
from pathlib import Path
from typing import Any

from amplify_wm.config import atomic_write_text, to_dict
from amplify_wm.pretrained import CheckpointError, atomic_dir, commit_dir, read_model_config
from policy.ensemble import ExecutionConfig

log = logging.getLogger(__name__)

BUNDLE_FORMAT = "amplify-policy-bundle"
BUNDLE_VERSION = 1
BUNDLE_JSON = "bundle.json"
STAGES = ("tokenizer", "forward", "inverse")
SIM_HZ = 80.0  # Meta-World's simulator rate (amplify_wm.sim.metaworld_env.CONTROL_HZ_SIM)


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
    need = {
        "cameras": _cameras(meta.get("data") or {}, int(vision["num_views"]), "inverse"),
        "trained_cameras": list((meta.get("data") or {}).get("views") or []),
        "image_size": [int(x) for x in vision["image_size"]],
    }
    for key in ("chunk_size", "action_dim", "proprio_dim", "use_codes", "code_length", "codebook_size"):
        need[key] = cfg[key]
    need["tokenizer_fingerprint"] = cfg.get("tokenizer_fingerprint") or None
    need["forward_fingerprint"] = cfg.get("forward_fingerprint") or None
    if need["use_codes"] and not need["tokenizer_fingerprint"]:
        raise CheckpointError(
            "the inverse model takes motion codes but records no tokenizer_fingerprint: "
            "it cannot be checked against a tokenizer"
        )
    return need


def forward_requirements(meta: dict[str, Any]) -> dict[str, Any]:
    cfg = meta["config"]
    data = meta.get("data") or {}
    if "text" not in meta:
        raise CheckpointError("the forward model's config.json records no text encoder ('text')")
    return {
        "cameras": _cameras(data, int(cfg["cond"]["num_views"]), "forward"),
        "num_views": int(cfg["cond"]["num_views"]),
        "image_size": [int(x) for x in cfg["cond"]["image_size"]],
        "code_length": int(cfg["code_length"]),
        "codebook_size": int(cfg["codebook_size"]),
        "tokenizer_fingerprint": cfg.get("tokenizer_fingerprint") or None,
        "text": meta["text"],
    }


def _stage_dir(path: str | os.PathLike, name: str) -> Path:
    from amplify_wm.pretrained import resolve_model_dir

    try:
        return resolve_model_dir(path)
    except CheckpointError as err:
        raise CheckpointError(f"{name}: {err}") from err


def _check_type(meta: dict, expected: str, where: Path) -> None:
    if meta["model_type"] != expected:
        raise CheckpointError(f"{where} holds a {meta['model_type']!r} model, expected a {expected!r} model")


def _planning_entries(tokenizer_dir, forward_dir, inverse_dir, inv: dict, orientation, stages: dict, problems: list):
    """The tokenizer's and the forward model's entries of an AMPLIFY bundle, into ``stages``; what does not
    match the inverse model, into ``problems``. Returns the text encoder and the tokenizer's fingerprint."""
    from amplify_wm.pretrained import fingerprint

    tok_meta, fwd_meta = _planning_stages(tokenizer_dir, forward_dir, inverse_dir)
    fwd = forward_requirements(fwd_meta)
    tok_fp = fingerprint(tokenizer_dir)
    stages["tokenizer"] = {"fingerprint": tok_fp}
    stages["forward"] = {"fingerprint": fingerprint(forward_dir), "tokenizer_fingerprint": fwd["tokenizer_fingerprint"]}
    stages["inverse"]["tokenizer_fingerprint"] = inv["tokenizer_fingerprint"]
    problems += _planning_problems(inv, fwd, tok_meta["config"], tok_fp, stages["forward"]["fingerprint"])
    if fwd_meta.get("frame_orientation") != orientation:
        problems.append(
            f"forward model frames turned {fwd_meta.get('frame_orientation')!r}, inverse model frames "
            f"{orientation!r} (data.orientation)"
        )
    return fwd["text"], tok_fp


def describe_bundle(
    tokenizer_dir: Path | None,
    forward_dir: Path | None,
    inverse_dir: Path,
    frame_stride: int = 4,
    sim_hz: float = SIM_HZ,
) -> dict[str, Any]:
    """``bundle.json`` for these stage directories; a ``CheckpointError`` when they do not belong together."""
    from amplify_wm.pretrained import fingerprint

    # 1. The inverse model fixes cameras, image size, chunk and whether codes are needed.
    inv_meta = read_model_config(inverse_dir)
    _check_type(inv_meta, "inverse", inverse_dir)
    inv = inverse_requirements(inv_meta)
    orientation = inv_meta.get("frame_orientation")  # LIBERO: how the stages turned the upside-down frames upright
    stages = {"inverse": {"fingerprint": fingerprint(inverse_dir)}}
    problems = []
    text = tok_fp = None
    if inv["use_codes"]:
        # 2. AMPLIFY: the tokenizer and the forward model must be there and match the inverse model.
        text, tok_fp = _planning_entries(tokenizer_dir, forward_dir, inverse_dir, inv, orientation, stages, problems)
    elif tokenizer_dir is not None or forward_dir is not None:
        problems.append(
            "the inverse model takes no motion codes (behaviour cloning): bundle it without --tokenizer and --forward"
        )
    if problems:
        raise CheckpointError("these stages do not belong together: " + "; ".join(problems))
    if frame_stride < 1 or not sim_hz > 0:
        raise CheckpointError(f"need frame_stride >= 1 and sim_hz > 0, got {frame_stride}, {sim_hz}")
    # 3. What the runtime reads back.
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


def _planning_stages(tokenizer_dir: Path | None, forward_dir: Path | None, inverse_dir: Path) -> tuple[dict, dict]:
    """The tokenizer's and the forward model's ``config.json``, both required by an inverse model that reads codes."""
    if tokenizer_dir is None or forward_dir is None:
        raise CheckpointError(
            f"the inverse model at {inverse_dir} takes motion codes: the bundle needs a "
            "tokenizer and a forward model (missing: "
            f"{[n for n, d in (('tokenizer', tokenizer_dir), ('forward', forward_dir)) if d is None]})"
        )
    tok_meta, fwd_meta = read_model_config(tokenizer_dir), read_model_config(forward_dir)
    _check_type(tok_meta, "tokenizer", tokenizer_dir)
    _check_type(fwd_meta, "forward", forward_dir)
    return tok_meta, fwd_meta


def _planning_problems(inv: dict, fwd: dict, tcfg: dict, tok_fp: str, fwd_fp: str) -> list[str]:
    """Where the tokenizer (config ``tcfg``, fingerprint ``tok_fp``), the forward model and the inverse
    model disagree."""
    problems = []
    if fwd["tokenizer_fingerprint"] != tok_fp:
        problems.append(
            f"the forward model was trained on the codes of tokenizer {fwd['tokenizer_fingerprint']}, "
            f"the bundled tokenizer is {tok_fp}"
        )
    if inv["tokenizer_fingerprint"] != tok_fp:
        problems.append(
            f"the inverse model was trained with tokenizer {inv['tokenizer_fingerprint']}, "
            f"the bundled tokenizer is {tok_fp}"
        )
    tok_codes = tcfg.get("code_length") or (int(tcfg["horizon"]) - 1)
    if fwd["code_length"] != tok_codes:
        problems.append(f"forward model code_length {fwd['code_length']} vs tokenizer {tok_codes}")
    if inv["forward_fingerprint"] and inv["forward_fingerprint"] != fwd_fp:
        problems.append(
            f"the inverse model was fine-tuned on the plans of forward model {inv['forward_fingerprint']}, "
            f"the bundled forward model is {fwd_fp}"
        )
    if int(inv["code_length"]) != fwd["code_length"] or int(inv["codebook_size"]) != fwd["codebook_size"]:
        problems.append(
            f"inverse model codes ({inv['code_length']} of {inv['codebook_size']}) vs forward model "
            f"({fwd['code_length']} of {fwd['codebook_size']})"
        )
    if fwd["image_size"] != inv["image_size"]:
        problems.append(f"forward image_size {fwd['image_size']} vs inverse image_size {inv['image_size']}")
    if fwd["num_views"] != len(inv["cameras"]):
        problems.append(f"forward model takes {fwd['num_views']} view(s), inverse cameras {inv['cameras']}")
    elif fwd["cameras"] != inv["cameras"]:
        problems.append(f"forward cameras {fwd['cameras']} vs inverse cameras {inv['cameras']}")
    if list(tcfg.get("image_size", inv["image_size"])) != inv["image_size"]:
        problems.append(f"tokenizer image_size {tcfg['image_size']} vs inverse image_size {inv['image_size']}")
    return problems


def save_bundle(
    out_dir: str | os.PathLike,
    tokenizer_dir: str | os.PathLike | None,
    forward_dir: str | os.PathLike | None,
    inverse_dir: str | os.PathLike,
    frame_stride: int = 4,
    execution: ExecutionConfig | None = None,
    sim_hz: float = SIM_HZ,
) -> Path:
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
        hint = (
            " (a single model? assemble a bundle with `amplify-wm bundle policy`)"
            if (directory / "config.json").is_file()
            else ""
        )
        raise CheckpointError(f"{directory} is not a policy bundle: no {BUNDLE_JSON}{hint}")
    try:
        desc = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise CheckpointError(f"{path} is not valid JSON: {err}") from err
    if desc.get("format") != BUNDLE_FORMAT:
        raise CheckpointError(f"{path} is not a policy bundle (format {desc.get('format')!r})")
    if int(desc.get("bundle_version", 0)) > BUNDLE_VERSION:
        raise CheckpointError(
            f"{path} has bundle version {desc['bundle_version']}, newer than this amplify-wm "
            f"({BUNDLE_VERSION}); upgrade amplify-wm"
        )
    needed = ("inverse",) if desc.get("kind") == "bc" else STAGES
    missing = [s for s in needed if not (directory / s / "config.json").is_file()]
    if missing:
        raise CheckpointError(f"policy bundle {directory} is missing stage(s) {missing}")
    for name in needed:
        recorded = desc["stages"].get(name, {}).get("fingerprint")
        actual = fingerprint(directory / name)
        if recorded != actual:
            raise CheckpointError(
                f"policy bundle {directory}: stage {name!r} was replaced after the bundle was "
                f"assembled (fingerprint {actual}, bundle.json says {recorded}); re-run "
                "`amplify-wm bundle policy`"
            )
    # The stages in the folder must still belong together (the same checks as at assembly).
    again = describe_bundle(
        directory / "tokenizer" if "tokenizer" in needed else None,
        directory / "forward" if "forward" in needed else None,
        directory / "inverse",
        int(desc["frame_stride"]),
    )
    for key in ("cameras", "image_size", "chunk_size", "action_dim", "proprio_dim", "kind", "tokenizer_fingerprint"):
        if again[key] != desc.get(key):
            raise CheckpointError(f"{path}: {key} is {desc.get(key)!r} but the stages say {again[key]!r}")
    return desc
