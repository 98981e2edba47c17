"""The video comparison over training seeds: each seed's `eval video` JSON (a motion model against the
text-only model of the same seed, the same clips or episodes and noise) -> every condition's mean
and spread over seeds, the paired differences per seed, and the targets' verdicts.

    .venv/bin/python scripts/experiments/video_seeds.py --evals runs/video/experiments64/eval_video_episodes_val.json \
        runs/video/experiments64_s1/eval_video_episodes_val.json --out docs/benchmarks/video64_episodes_seeds.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from amplify_wm.config import atomic_write_text
from amplify_wm.seeds import exceeds_spread, over_seeds, paired_over_seeds

CONDITIONS = ("copy_first_frame", "text_only", "predicted_tokens", "true_tokens", "shuffled_tokens")
# (name, a, b, target in dB or None): the difference a - b per seed, and the target it must reach (None: reported only).
DIFFERENCES = (
    ("text only - copy", "text_only", "copy_first_frame", 1.0),
    ("+ predicted - text only", "predicted_tokens", "text_only", 0.5),
    ("+ true - text only", "true_tokens", "text_only", None),
    ("+ true - + predicted", "true_tokens", "predicted_tokens", 0.0),
    ("+ other clip's - + true", "shuffled_tokens", "true_tokens", None),
)


def aggregate(evals: list[dict]) -> dict:
    """Per condition and metric the summary over seeds; per difference the paired one and its verdict."""
    shared = [c for c in CONDITIONS if all(c in e for e in evals)]
    out = {
        "seeds": len(evals),
        "checkpoints": [e["checkpoint"] for e in evals],
        "samples_per_seed": [e.get("samples_per_condition", e.get("clips")) for e in evals],
        "sampler": sorted({f"{e['sampler']}-{e['steps']}" for e in evals}),
        "conditions": {},
        "differences": {},
    }
    for c in shared:
        out["conditions"][c] = {
            m: over_seeds([e[c][m] for e in evals])
            for m in ("psnr", "ssim", "lpips")
            if all(e[c].get(m) is not None for e in evals)
        }
    for name, a, b, target in DIFFERENCES:
        if a in shared and b in shared:
            d = paired_over_seeds([e[a]["psnr"] for e in evals], [e[b]["psnr"] for e in evals])
            d["target_db"] = target
            d["met"] = None if target is None else exceeds_spread(d, target)
            out["differences"][name] = d
    out["per_task"] = per_task(evals)
    out["per_segment"] = per_segment(evals)
    return out


def per_segment(evals: list[dict]) -> dict:
    """Per chained segment in every seed's JSON, + predicted tokens minus text only, paired per seed."""
    if not all("per_segment_psnr" in e.get(c, {}) for e in evals for c in ("text_only", "predicted_tokens")):
        return {}
    segments = sorted(set.intersection(*(set(e["text_only"]["per_segment_psnr"]) for e in evals)), key=int)
    return {
        k: paired_over_seeds(
            [e["predicted_tokens"]["per_segment_psnr"][k] for e in evals],
            [e["text_only"]["per_segment_psnr"][k] for e in evals],
        )
        for k in segments
    }


def per_task(evals: list[dict]) -> dict:
    """Per task in every seed's JSON, + predicted and + true tokens minus text only, paired per seed.

    Where does a missed gain go? A task whose difference keeps its sign in every seed
    points at the tokens; one whose sign follows the seed points at the training run. With few
    seeds and episodes per task this is a pointer, not a test.
    """
    rows = {}
    if not all(c in e and "per_task" in e[c] for e in evals for c in ("text_only", "predicted_tokens", "true_tokens")):
        return rows
    tasks = sorted(set.intersection(*(set(e["text_only"]["per_task"]) for e in evals)))
    for task in tasks:
        psnr = lambda e, c: e[c]["per_task"][task]["psnr"]  # noqa: E731
        rows[task] = {"n_per_seed": [e["text_only"]["per_task"][task]["n"] for e in evals]}
        for name, c in (("predicted - text only", "predicted_tokens"), ("true - text only", "true_tokens")):
            d = paired_over_seeds([psnr(e, c) for e in evals], [psnr(e, "text_only") for e in evals])
            d["same_sign_every_seed"] = all(v > 0 for v in d["values"]) or all(v < 0 for v in d["values"])
            rows[task][name] = d
    return rows


def _pm(s: dict, digits: int) -> str:
    sd = "–" if s["sd"] is None else f"{s['sd']:.{digits}f}"
    return f"{s['mean']:.{digits}f} ± {sd}"


def table(agg: dict) -> str:
    seeds = agg["seeds"]
    lines = [
        "| condition | "
        + " | ".join(f"PSNR seed {s}" for s in range(seeds))
        + " | PSNR mean ± s.d. | SSIM mean ± s.d. |",
        "|---|" + "---|" * (seeds + 2),
    ]
    for c, m in agg["conditions"].items():
        lines.append(
            f"| {c} | "
            + " | ".join(f"{v:.2f}" for v in m["psnr"]["values"])
            + f" | {_pm(m['psnr'], 2)} | {_pm(m['ssim'], 3)} |"
        )
    lines += [
        "",
        "| paired difference (dB) | "
        + " | ".join(f"seed {s}" for s in range(seeds))
        + " | mean ± s.d. | target | met |",
        "|---|" + "---|" * (seeds + 3),
    ]
    for name, d in agg["differences"].items():
        target = "–" if d["target_db"] is None else f"≥ {d['target_db']:+.1f}, above the spread"
        met = "–" if d["met"] is None else ("yes" if d["met"] else "no")
        lines.append(
            f"| {name} | " + " | ".join(f"{v:+.2f}" for v in d["values"]) + f" | {_pm(d, 2)} | {target} | {met} |"
        )
    if agg.get("per_task"):
        lines += [
            "",
            "| task (samples per seed) | + predicted − text only, per seed (dB) | mean | same sign | "
            "+ true − text only, per seed | mean | same sign |",
            "|---|---|---|---|---|---|---|",
        ]
        for task, r in agg["per_task"].items():
            cells = [f"{task} ({'/'.join(map(str, r['n_per_seed']))})"]
            for name in ("predicted - text only", "true - text only"):
                d = r[name]
                cells += [
                    " / ".join(f"{v:+.2f}" for v in d["values"]),
                    f"{d['mean']:+.2f}",
                    "yes" if d["same_sign_every_seed"] else "no",
                ]
            lines.append("| " + " | ".join(cells) + " |")
    if agg.get("per_segment"):
        lines += ["", "| segment | + predicted − text only, per seed (dB) | mean ± s.d. |", "|---|---|---|"]
        for k, d in agg["per_segment"].items():
            lines.append(f"| {k} | " + " / ".join(f"{v:+.2f}" for v in d["values"]) + f" | {_pm(d, 2)} |")
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--evals", nargs="+", required=True, help="one `eval video` JSON per training seed")
    p.add_argument("--out", default=None, help="write the aggregate here (JSON)")
    args = p.parse_args()
    evals = [json.loads(Path(f).read_text()) for f in args.evals]
    modes = {e.get("mode", "clips") for e in evals}
    if len(modes) > 1:
        raise SystemExit(f"the JSONs mix evaluations ({sorted(modes)}): give one kind per call")
    agg = aggregate(evals)
    agg["mode"], agg["evals"] = modes.pop(), args.evals
    if args.out:
        atomic_write_text(Path(args.out), json.dumps(agg, indent=2))
    print(table(agg))


if __name__ == "__main__":
    main()
