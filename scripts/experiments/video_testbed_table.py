"""The video testbed's table: every row's PSNR, SSIM and motion adherence over training seeds, and each
token row against text only, paired by clip.

    python scripts/experiments/video_testbed_table.py --evals runs/video/testbed/motion_s*/eval_ddpm100.json \
        --out docs/benchmarks/video_testbed_ddpm100.json

Each evaluation JSON is one training seed's ``eval video`` (the motion model beside its text-only
baseline, same clips and noise). Per row: the mean over seeds of the per-seed means, and the
seeds' spread. Per token row minus text only: the per-clip differences of every seed pooled
(the same clips, each seed's own pair of models), with their standard error, and each seed's
mean difference.

``--versus`` (one evaluation per seed, in the same order, on the same clips) adds each token row
against that row of the other evaluations, paired by clip: the warp models (``geometry: warp``)
against the paper's conditioning,

    python scripts/experiments/video_testbed_table.py --evals runs/video/testbed/warp_s*/eval_ddim10.json \
        --versus runs/video/testbed/motion_s*/eval_ddim10.json --out docs/benchmarks/video_testbed_warp_ddim10.json

Both must have scored the same text-only baseline, whose rows must then be equal clip for clip
(the same clips and noise), or nothing is paired.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

ROWS = ("copy_first_frame", "text_only", "predicted_tokens", "true_tokens", "shuffled_tokens")
TOKEN_ROWS = ("predicted_tokens", "true_tokens", "shuffled_tokens")


def _mean_sem(values: list[float]) -> dict:
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], np.float64)
    return {
        "mean": float(v.mean()) if len(v) else None,
        "sem": float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else None,
        "n": int(len(v)),
    }


def table(evals: list[dict]) -> dict:
    out = {
        "seeds": len(evals),
        "clips": [e["clips"] for e in evals],
        "sampler": sorted({f"{e['sampler']}-{e['steps']}" for e in evals}),
        "rows": {},
        "minus_text_only": {},
    }
    if len(out["sampler"]) != 1:
        raise SystemExit(f"the evaluations use different samplers {out['sampler']}: one sampler per table")
    for row in ROWS + ("real",):
        per_seed = {}
        for metric in ("psnr", "ssim"):
            if row != "real" and all(row in e for e in evals):
                per_seed[metric] = [e[row][metric] for e in evals]
        for ref in ("vs_true", "vs_real", "vs_codes"):
            vals = [e.get("adherence", {}).get(row, {}).get(ref, {}).get("delta_auc") for e in evals]
            if all(v is not None for v in vals):
                per_seed[f"delta_auc_{ref}"] = vals
        if per_seed:
            out["rows"][row] = {
                k: {"mean": float(np.mean(v)), "per_seed": v, "sd": float(np.std(v, ddof=1)) if len(v) > 1 else None}
                for k, v in per_seed.items()
            }
    for row in TOKEN_ROWS:
        if not all(row in e and "text_only" in e for e in evals):
            continue
        diff = {}
        for metric in ("psnr", "ssim"):
            pooled = [
                d
                for e in evals
                for d in np.subtract(e[row][f"{metric}_per_sample"], e["text_only"][f"{metric}_per_sample"])
            ]
            diff[metric] = {
                **_mean_sem(pooled),
                "per_seed": [
                    float(np.mean(np.subtract(e[row][f"{metric}_per_sample"], e["text_only"][f"{metric}_per_sample"])))
                    for e in evals
                ],
            }
        pooled = []
        for e in evals:
            mine = e["adherence"][row]["vs_true"]["delta_auc_per_clip"]
            base = e["adherence"]["text_only"]["vs_true"]["delta_auc_per_clip"]
            pooled += [a - b for a, b in zip(mine, base) if a is not None and b is not None]
        diff["delta_auc_vs_true"] = _mean_sem(pooled)
        out["minus_text_only"][row] = diff
    return out


def _paired(mine: list[float], base: list[float]) -> list[float]:
    return [a - b for a, b in zip(mine, base) if a is not None and b is not None and np.isfinite(a) and np.isfinite(b)]


def versus(evals: list[dict], others: list[dict]) -> dict:
    """Each token row of ``evals`` minus the same row of ``others`` (seed by seed), paired by clip."""
    if len(evals) != len(others):
        raise SystemExit(f"--versus needs one evaluation per seed: {len(evals)} against {len(others)}")
    for e, o in zip(evals, others):
        if e["text_only"]["psnr_per_sample"] != o["text_only"]["psnr_per_sample"]:
            raise SystemExit(
                "the text-only rows differ clip for clip: the evaluations are not on the same clips, baseline and noise"
            )
    out = {}
    for row in TOKEN_ROWS:
        if not all(row in e and row in o for e, o in zip(evals, others)):
            continue
        diff = {}
        for metric in ("psnr", "ssim"):
            key = f"{metric}_per_sample"
            per_seed = [_paired(e[row][key], o[row][key]) for e, o in zip(evals, others)]
            diff[metric] = {
                **_mean_sem([d for s in per_seed for d in s]),
                "per_seed": [float(np.mean(s)) for s in per_seed],
            }
        per_seed = [
            _paired(
                e["adherence"][row]["vs_true"]["delta_auc_per_clip"],
                o["adherence"][row]["vs_true"]["delta_auc_per_clip"],
            )
            for e, o in zip(evals, others)
        ]
        diff["delta_auc_vs_true"] = {
            **_mean_sem([d for s in per_seed for d in s]),
            "per_seed": [float(np.mean(s)) for s in per_seed],
        }
        out[row] = diff
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--evals", nargs="+", required=True)
    parser.add_argument("--versus", nargs="+", default=None, help="the same row of these, paired by clip")
    parser.add_argument("--out", default=None)
    args = parser.parse_args(argv)
    evals = [json.loads(Path(p).read_text()) for p in args.evals]
    result = {"evals": args.evals, **table(evals)}
    if args.versus:
        result["versus"] = args.versus
        result["minus_versus"] = versus(evals, [json.loads(Path(p).read_text()) for p in args.versus])
    text = json.dumps(result, indent=2)
    if args.out:
        tmp = Path(args.out).with_suffix(".partial")
        tmp.write_text(text)
        tmp.replace(args.out)
    print(text)


if __name__ == "__main__":
    main()
