"""The video branch's part of the main job (``amplify-wm run``): the motion-conditioned video model
(AMPLIFY) and the text-only one (AVDC), trained on the main job's data with its tokenizer, then
``eval video`` on the held-out episodes: text only vs text + predicted vs text + true tokens,
the same seeds for every condition. Returns the report's sections.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

from amplify_wm.commands.main_job import reject_owned
from amplify_wm.config import load_config, to_dict
from amplify_wm.pretrained import fingerprint
from amplify_wm.report import Figure, Section, Table
from amplify_wm.training.runs import dotted, stable_config, stable_hash, train_side_by_side


@dataclasses.dataclass
class MainVideoConfig:
    """``branches.video`` of the main job."""

    train: str = "configs/video/tiny.yaml"  # the preset of both video models
    overrides: dict[str, Any] = dataclasses.field(default_factory=dict)  # TrainVideoConfig keys over it
    text_only: bool = True  # also train the text-only baseline (AVDC) with the same steps and seed
    parallel: bool = True  # train both models at once, one process and one thread each
    eval: dict[str, Any] = dataclasses.field(default_factory=dict)  # EvalVideoConfig keys (seeds, max_clips, ...)


_OWN_TRAIN = ("data.data", "data.tracks", "data.views", "tokenizer", "out_dir", "cache_dir", "model.use_motion")
_OWN_EVAL = ("checkpoint", "baseline", "forward", "cache_dir", "out")


def main_job(cfg: MainVideoConfig, ctx) -> list[Section]:
    from video_diffusion.evaluate import EvalVideoConfig, eval_video
    from video_diffusion.train import TrainVideoConfig, train_video

    over = dotted(cfg.overrides)
    reject_owned(over, _OWN_TRAIN, "branches.video.overrides")
    reject_owned(dotted(cfg.eval), _OWN_EVAL, "branches.video.eval")
    out = ctx.out_dir / "video"
    tok_fp = fingerprint(ctx.tokenizer)
    # 1. Both models: the same preset, steps and seed; the baseline reads no motion codes.
    variants = {"motion": {"model.use_motion": True, "tokenizer": ctx.tokenizer}}
    if cfg.text_only:
        variants["text_only"] = {"model.use_motion": False, "tokenizer": None}
    models, jobs = {}, []
    for name, own in variants.items():
        train = load_config(
            TrainVideoConfig,
            cfg.train,
            {**over, **ctx.data_overrides(), **own, "out_dir": str(out / name), "cache_dir": ctx.cache_dir},
        )
        key = stable_hash(
            {
                "stage": "video",
                "config": stable_config(train),
                "data": ctx.data_key,
                "tokenizer": tok_fp if own["tokenizer"] else None,
            }
        )
        models[name] = str(out / name / "model")
        jobs.append(("video", train, key, train_video))
    # Both models train at once, one thread each: on 2 cores that beats one after the other on two
    # threads (a small model's step scales poorly over threads). Each resumes or skips on its own key.
    ctx.run_stage(
        "train_video",
        stable_hash([job[2] for job in jobs]),
        lambda: train_side_by_side(jobs, cfg.parallel),
        tuple(models.values()),
    )
    # 2. The evaluation: every condition on the same held-out clips and noise.
    result_json = out / "eval_video_val.json"
    ev = load_config(
        EvalVideoConfig,
        None,
        {
            **dotted(cfg.eval),
            "checkpoint": models["motion"],
            "baseline": models.get("text_only"),
            "forward": ctx.forward,
            "cache_dir": ctx.cache_dir,
            "out": str(result_json),
        },
    )
    key = stable_hash(
        {"eval": to_dict(ev), "models": [fingerprint(m) for m in models.values()], "forward": fingerprint(ctx.forward)}
    )
    ctx.run_stage("eval_video", key, lambda: eval_video(ev), (result_json,))
    return sections(json.loads(result_json.read_text()), out)


def text_encoder_name(text: dict | None) -> str:
    """What read the instructions, for the report: T5's token states, or the offline MiniLM's."""
    if not text:
        return "encoder not recorded (an older evaluation)"
    if text["name"] == "t5":
        return f"T5 token states ({text.get('path') or 't5-small'}, the paper's encoder)"
    return (
        f"the offline all-MiniLM-L6-v2's token states{'' if text.get('path') is None else ' (' + text['path'] + ')'}; "
        "no T5 weights were found here (the paper uses T5, AVDC CLIP-B/32)"
    )


def sections(result: dict, out: Path) -> list[Section]:
    """The metrics table (PSNR, SSIM, LPIPS with standard errors), the clip grid and learning curves."""
    names = {
        "copy_first_frame": "copy the first frame (no model)",
        "text_only": "text only (AVDC)",
        "predicted_tokens": "text + predicted motion tokens (AMPLIFY)",
        "true_tokens": "text + true motion tokens (upper bound)",
    }

    def cell(r: dict, m: str):
        if r.get(m) is None:
            return None
        sem = r.get(f"{m}_sem")
        return f"{r[m]:.3f}" + ("" if sem is None else f" ± {sem:.3f}")

    names = {**names, "shuffled_tokens": "text + another clip's true tokens (control)"}
    rows = [
        [label, cell(result[k], "psnr"), cell(result[k], "ssim"), cell(result[k], "lpips"), result[k]["n"]]
        for k, label in names.items()
        if k in result
    ]
    text = [
        f"{result['clips']} held-out clips × {result['seeds']} seed(s), {result['image_size'][0]} px, "
        f"{result['frames_scored_per_clip']} generated frames scored per clip (not the given first frame), "
        f"{result['sampler'].upper()}-{result['steps']}, guidance {result['guidance']}. The forward model's "
        f"predicted tokens match the true ones {100 * result['predicted_token_accuracy']:.1f}% of the time.",
        f"Instruction tokens: {text_encoder_name(result.get('text_encoder'))}.",
    ]
    copy, text_only = result.get("copy_first_frame", {}).get("psnr"), result.get("text_only", {}).get("psnr")
    if copy is not None and text_only is not None and text_only <= copy:
        text.append(
            f"Text only scores {copy - text_only:.2f} dB below copying the first frame: this video model does "
            "not yet predict the future, so its token rows say nothing yet about what motion tokens add."
        )
    if not result.get("lpips_available"):
        text.append(f"LPIPS unavailable: {result.get('lpips_unavailable')}")
    figures = []
    if result.get("gif") and Path(result["gif"]).is_file():
        figures.append(Figure(result["gif"], "held-out clips: the real clip, then each condition's generated clip"))
    for name in ("motion", "text_only"):  # this run's models (not a replaced run's ``<name>.previous``)
        curve = out / name / "learning_curves.png"
        if curve.is_file():
            figures.append(Figure(curve, f"video model ({name}): learning curves"))
    tables = [Table(["condition", "PSNR ↑ (dB)", "SSIM ↑", "LPIPS ↓", "samples"], rows, "mean ± standard error")]
    adherence = result.get("adherence")
    if adherence:
        tables.append(adherence_table(adherence, names))
        text.append(
            "Motion adherence: each clip is tracked with the optical-flow tracker from the 20 × 20 grid and "
            "its tracks are scored on the points the real clip moves, against the real clip's true tracks "
            "and against the tracks its conditioning tokens decode to. 'real clip' is the real frames "
            "tracked alike: what the tracker reaches at this frame size."
        )
    return [Section("Video: motion-conditioned vs text-only diffusion", text=text, tables=tables, figures=figures)]


def adherence_table(adherence: dict, names: dict) -> Table:
    """Δ_AUC and pixel accuracy of the tracked clips, per row, on moving points."""

    def cell(r: dict | None, m: str):
        if not r or r.get(m) is None:
            return None
        sem = r.get(f"{m}_sem")
        return f"{r[m]:.3f}" + ("" if sem is None else f" ± {sem:.3f}")

    labels = {"real": "real clip (the tracker's ceiling)", **names}
    rows = [
        [
            label,
            cell(adherence[k].get("vs_true"), "delta_auc"),
            cell(adherence[k].get("vs_true"), "pixel_accuracy"),
            cell(adherence[k].get("vs_codes"), "delta_auc"),
            adherence[k]["vs_true"]["n"],
        ]
        for k, label in labels.items()
        if k in adherence
    ]
    return Table(
        ["clip", "ΔAUC vs true tracks ↑", "pixel acc. vs true ↑", "ΔAUC vs its tokens' tracks ↑", "clips"],
        rows,
        "motion adherence on moving points, mean ± standard error",
    )
