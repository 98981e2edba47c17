"""AMPLIFY's premise on the video testbed (scripts/experiments/video_premise.sh): one motion model's
clips planned by forward models trained on different amounts of action-free video, paired by clip.

    python scripts/experiments/video_premise_table.py \
        --testbed docs/benchmarks/video_testbed/motion_s0_eval_ddim10.json \
        --evals own=runs/video/testbed/motion_s0/eval_own_ddim10.json \
                many=runs/video/testbed/motion_s0/eval_many_ddim10.json \
                main=runs/video/testbed/motion_s0/eval_main_ddim10.json \
        --unseen many=runs/video/testbed/motion_s0/eval_unseen_many_ddim10.json \
                 main=runs/video/testbed/motion_s0/eval_unseen_main_ddim10.json \
        --out docs/benchmarks/video_premise_ddim10.json

``--testbed`` is the same motion model's committed evaluation beside its text-only baseline (same
clips, noise and sampler). Its text-only row is paired with these evaluations only where the true
tokens' row reproduces clip for clip (the model and the sampling are then the same), which the
output says (``reproduces_testbed``). Every difference is a mean over clips of per-clip
differences, with its standard error.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

METRICS = ("psnr", "ssim")


def _diff(a: list, b: list) -> dict:
    """Mean and standard error of the per-clip differences a - b, over the clips where both are scored
    (a clip without moving points has no ΔAUC)."""
    pairs = [(x, y) for x, y in zip(a, b, strict=True) if x is not None and y is not None]
    d = np.asarray([x - y for x, y in pairs], np.float64)
    sem = float(d.std(ddof=1) / np.sqrt(len(d))) if len(d) > 1 else None
    return {"mean": float(d.mean()) if len(d) else None, "sem": sem, "n": len(d)}


def _row(ev: dict, name: str) -> dict:
    row, adh = ev[name], ev["adherence"].get(name, {}).get("vs_true", {})
    return {
        "psnr": row["psnr"],
        "ssim": row["ssim"],
        "n": row.get("n"),
        "delta_auc": adh.get("delta_auc"),
        "pixel_accuracy": adh.get("pixel_accuracy"),
    }


def _paired(ev_a: dict, row_a: str, ev_b: dict, row_b: str) -> dict:
    out = {m: _diff(ev_a[row_a][f"{m}_per_sample"], ev_b[row_b][f"{m}_per_sample"]) for m in METRICS}
    da = ev_a["adherence"][row_a]["vs_true"]["delta_auc_per_clip"]
    db = ev_b["adherence"][row_b]["vs_true"]["delta_auc_per_clip"]
    out["delta_auc"] = _diff(da, db)
    return out


def _per_sample(ev: dict, row: str) -> list[float]:
    return ev[row]["psnr_per_sample"]


def table(testbed: dict, evals: dict[str, dict], unseen: dict[str, dict]) -> dict:
    """The premise's rows on the testbed's clips and on the tasks the video model never saw."""
    out: dict = {"testbed_clips": {}, "unseen_tasks": {}}
    ref = next(iter(evals.values()))
    gap = np.abs(np.asarray(_per_sample(ref, "true_tokens")) - np.asarray(_per_sample(testbed, "true_tokens")))
    reproduces = bool(len(gap) and gap.max() < 1e-6)
    out["reproduces_testbed"] = {"true_tokens_max_psnr_gap": float(gap.max()), "paired_with_text_only": reproduces}
    t = out["testbed_clips"]
    t["true_tokens"] = _row(ref, "true_tokens")
    t["copy_first_frame"] = {"psnr": ref["copy_first_frame"]["psnr"], "ssim": ref["copy_first_frame"]["ssim"]}
    if reproduces:
        t["text_only"] = _row(testbed, "text_only")
        t["true_tokens_minus_text_only"] = _paired(ref, "true_tokens", testbed, "text_only")
    for name, ev in evals.items():
        row = {
            **_row(ev, "predicted_tokens"),
            "token_accuracy": ev["predicted_token_accuracy"],
            "per_task_psnr": {k: v["psnr"] for k, v in ev["predicted_tokens"]["per_task"].items()},
        }
        if reproduces:
            row["minus_text_only"] = _paired(ev, "predicted_tokens", testbed, "text_only")
        row["minus_true_tokens"] = _paired(ev, "predicted_tokens", ev, "true_tokens")
        for other, ev_o in evals.items():
            if other != name:
                row[f"minus_{other}"] = _paired(ev, "predicted_tokens", ev_o, "predicted_tokens")
        t[f"predicted_by_{name}"] = row
    u = out["unseen_tasks"]
    for name, ev in unseen.items():
        u.setdefault("clips", ev["clips"])
        u.setdefault("true_tokens", _row(ev, "true_tokens"))
        u.setdefault(
            "copy_first_frame", {"psnr": ev["copy_first_frame"]["psnr"], "ssim": ev["copy_first_frame"]["ssim"]}
        )
        row = {
            **_row(ev, "predicted_tokens"),
            "token_accuracy": ev["predicted_token_accuracy"],
            "minus_true_tokens": _paired(ev, "predicted_tokens", ev, "true_tokens"),
            "per_task_psnr": {k: v["psnr"] for k, v in ev["predicted_tokens"]["per_task"].items()},
        }
        for other, ev_o in unseen.items():
            if other != name:
                row[f"minus_{other}"] = _paired(ev, "predicted_tokens", ev_o, "predicted_tokens")
        u[f"predicted_by_{name}"] = row
    return out


def _named(pairs: list[str]) -> dict[str, dict]:
    return {p.split("=", 1)[0]: json.loads(Path(p.split("=", 1)[1]).read_text()) for p in pairs}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--testbed", type=Path, required=True)
    parser.add_argument("--evals", nargs="+", required=True, help="name=eval.json on the testbed's clips")
    parser.add_argument("--unseen", nargs="*", default=[], help="name=eval.json on the unseen tasks")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    result = table(json.loads(args.testbed.read_text()), _named(args.evals), _named(args.unseen))
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
