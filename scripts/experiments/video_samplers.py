"""The sampler comparison: one model's `eval video` JSONs on the same episodes under several samplers
-> per sampler its wall time, PSNR / SSIM / sharpness, its gain over copying the first frame, and its
difference to the reference sampler (DDPM-100, AVDC's), paired by episode where both JSONs have
per-episode PSNRs.

    E=runs/video/experiments64_fp32_text/eval
    .venv/bin/python scripts/experiments/video_samplers.py --reference $E/episodes_ddpm100_33.json \
        --evals $E/episodes_ddim10_eta{0,1}_33.json --out docs/benchmarks/samplers.json

The target is "the fast sampler >= 8x faster at <= 0.5 dB below the reference": the speed-up is only
read from runs timed alike (the same threads, nothing else running), which ``--same_conditions`` vouches for.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from amplify_wm.config import atomic_write_text
from video_diffusion.metrics import summary

MAX_LOSS_DB, MIN_SPEEDUP = 0.5, 8.0


def _name(e: dict) -> str:
    eta = f" η={e['eta']:g}" if e["sampler"] == "ddim" else ""
    return f"{e['sampler']}-{e['steps']}{eta}"


def _check_same_episodes(ref: dict, e: dict, where: str) -> None:
    if e["checkpoint"] != ref["checkpoint"]:
        raise ValueError(f"{where} scores {e['checkpoint']}, the reference {ref['checkpoint']}: one model only")
    copy_ref, copy_e = ref["copy_first_frame"], e["copy_first_frame"]
    if "psnr_per_sample" in copy_ref and "psnr_per_sample" in copy_e:  # the copy row is deterministic per episode
        same = copy_ref["psnr_per_sample"] == copy_e["psnr_per_sample"]
    else:  # an older JSON: its count and mean
        same = copy_ref["n"] == copy_e["n"] and abs(copy_ref["psnr"] - copy_e["psnr"]) < 1e-9
    if not same:
        raise ValueError(f"{where} was not scored on the reference's episodes (its copy-the-first-frame row differs)")


def compare(ref: dict, evals: list[dict], condition: str = "text_only", same_conditions: bool = False) -> dict:
    """The reference and every other run of one model on the same episodes, side by side."""
    rows = {}
    for e in [ref] + evals:
        if condition not in e:
            raise ValueError(f"{_name(e)} has no {condition!r} row")
        r, gain = e[condition], e[f"{condition}_minus_copy_first_frame"]
        row = {
            "sampler": e["sampler"],
            "steps": e["steps"],
            "eta": e.get("eta", 0.0),
            "wall_s": e["wall_s"],
            "psnr": r["psnr"],
            "psnr_sem": r["psnr_sem"],
            "ssim": r["ssim"],
            "sharpness": r.get("sharpness"),
            "minus_copy_first_frame": {"psnr": gain["psnr"], "psnr_sem": gain["psnr_sem"]},
        }
        if e is not ref:
            mine, theirs = r.get("psnr_per_sample"), ref[condition].get("psnr_per_sample")
            if mine is not None and theirs is not None:
                d = summary({"psnr": (np.asarray(mine) - np.asarray(theirs)).tolist()})
                row["minus_reference"] = {"psnr": d["psnr"], "psnr_sem": d["psnr_sem"], "paired": True}
            else:  # an older JSON without per-episode scores: the difference of the means
                row["minus_reference"] = {"psnr": r["psnr"] - ref[condition]["psnr"], "psnr_sem": None, "paired": False}
            row["speedup"] = ref["wall_s"] / e["wall_s"]
            row["within_loss"] = row["minus_reference"]["psnr"] >= -MAX_LOSS_DB
            row["met"] = (row["within_loss"] and row["speedup"] >= MIN_SPEEDUP) if same_conditions else None
        rows[_name(e)] = row
    return {
        "checkpoint": ref["checkpoint"],
        "condition": condition,
        "episodes": ref["episodes"],
        "reference": _name(ref),
        "same_conditions": same_conditions,
        "samplers": rows,
    }


def table(out: dict) -> str:
    f = lambda v, d: "–" if v is None else f"{v:.{d}f}"  # noqa: E731
    lines = [
        f"| {out['condition']}, {out['episodes']} episodes | wall (s) | PSNR | SSIM | sharpness | − copy (dB) | "
        f"− {out['reference']} (dB) | speed-up | target met |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in out["samplers"].items():
        g, d = r["minus_copy_first_frame"], r.get("minus_reference")
        diff = "–" if d is None else f"{d['psnr']:+.2f}" + (f" ± {d['psnr_sem']:.2f}" if d["paired"] else " (unpaired)")
        speed = f"{r['speedup']:.1f}×" if "speedup" in r and out["same_conditions"] else "–"  # only when timed alike
        met = "–" if r.get("met") is None else ("yes" if r["met"] else "no")
        lines.append(
            f"| {name} | {r['wall_s']:.0f} | {f(r['psnr'], 2)} ± {f(r['psnr_sem'], 2)} | {f(r['ssim'], 3)} | "
            f"{f(r['sharpness'], 2)} | {g['psnr']:+.2f} ± {f(g['psnr_sem'], 2)} | {diff} | {speed} | {met} |"
        )
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--reference", required=True, help="the reference sampler's eval video JSON (DDPM-100)")
    p.add_argument("--evals", nargs="+", required=True, help="the same model's JSONs under other samplers")
    p.add_argument("--condition", default="text_only")
    p.add_argument("--same_conditions", action="store_true", help="every run was timed alike: read the speed-up")
    p.add_argument("--out")
    args = p.parse_args()
    ref = json.loads(Path(args.reference).read_text())
    evals = [json.loads(Path(f).read_text()) for f in args.evals]
    for f, e in zip(args.evals, evals):
        _check_same_episodes(ref, e, f)
    out = compare(ref, evals, args.condition, args.same_conditions)
    out["files"] = {"reference": args.reference, "evals": args.evals}
    print(table(out))
    if args.out:
        atomic_write_text(Path(args.out), json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
