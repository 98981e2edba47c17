"""Does a greedy plan depend on the batch it is decoded in? The forward model's held-out plans
decoded one window at a time and in batches (a LIBERO evaluation decodes the environments of one
batch together), with each plan's smallest logit margin between its greedy code and the runner-up,
and the largest change of a margin when the same plans are scored in batches of another size.

    OMP_NUM_THREADS=1 .venv/bin/python scripts/experiments/plan_batch_invariance.py \
        --forward runs/forward/libero_object --sizes 1 8 32 \
        --out docs/benchmarks/plan_batch_invariance_libero_object.json

A row's float result can depend on how many rows share its matrix products (the CPU kernels block
them differently). Where a greedy step's margin is below that difference, the argmax, and with
it the plan, can change with the batch. In closed loop with temporal ensembling the policy plans
every control step (up to 500 per LIBERO episode), so a rare flip per plan is a likely one per
episode, after which the two rollouts no longer see the same images.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from amplify_wm.config import atomic_write_text, build_config  # noqa: E402
from amplify_wm.data import keys  # noqa: E402
from amplify_wm.data.dataset import DataConfig  # noqa: E402
from amplify_wm.data.inputs import make_inputs  # noqa: E402
from amplify_wm.models.encoders import TextEncoderConfig  # noqa: E402
from amplify_wm.models.forward import TEXT_EMB, ForwardModel  # noqa: E402
from amplify_wm.models.tokenizer import load_tokenizer  # noqa: E402
from amplify_wm.pretrained import (
    read_model_config,  # noqa: E402
    resolve_model_dir,  # noqa: E402
)
from amplify_wm.training.trainer import default_collate  # noqa: E402

MARGINS = (1e-5, 1e-4, 1e-3, 1e-2)


def chunks(batch: dict, size: int):
    """``batch``'s rows ``size`` at a time, in order: (start, the sub-batch)."""
    n = next(iter(batch.values())).shape[0]
    for s in range(0, n, size):
        yield s, {k: v[s : s + size] for k, v in batch.items()}


@torch.no_grad()
def plans_in_batches(model: ForwardModel, batch: dict, size: int) -> torch.Tensor:
    """(n l) greedy plans of the n windows of ``batch``, decoded ``size`` at a time."""
    return torch.cat([model.generate(part) for _, part in chunks(batch, size)])


@torch.no_grad()
def greedy_margins(model: ForwardModel, batch: dict, plans: torch.Tensor) -> torch.Tensor:
    """(n l) logit of each plan's code minus the best other code's, at the step it was chosen
    (the plan fed back as the model's own previous codes, as decoding does)."""
    logits = model.code_logits(batch, plans).float()  # (n l k)
    chosen = logits.gather(-1, plans[..., None])[..., 0]
    others = logits.scatter(-1, plans[..., None], float("-inf")).amax(-1)
    return chosen - others  # negative where the plan's code is not this pass's argmax


def compare(plans: dict[int, torch.Tensor], margins: torch.Tensor) -> dict:
    """Plans of every batch size against the first size's, and the margins' distribution."""
    sizes = list(plans)
    ref = plans[sizes[0]]
    smallest = margins.min(dim=1).values  # (n): how close each plan came to another code
    return {
        "windows": int(ref.shape[0]),
        "code_length": int(ref.shape[1]),
        "reference_batch_size": sizes[0],
        "plans_differing": {str(s): int((plans[s] != ref).any(1).sum()) for s in sizes[1:]},
        "codes_differing": {str(s): int((plans[s] != ref).sum()) for s in sizes[1:]},
        "plans_with_a_margin_below": {f"{m:g}": int((smallest < m).sum()) for m in MARGINS},
        "steps_with_a_margin_below": {f"{m:g}": int((margins < m).sum()) for m in MARGINS},
        "median_smallest_margin": float(smallest.median()),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--forward", required=True, help="forward model run folder or model dir")
    ap.add_argument("--split", default="val")
    ap.add_argument("--windows", type=int, default=640, help="the first N windows of the split")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 8, 32], help="batch sizes; the first is the reference")
    ap.add_argument("--cache_dir", default="runs/cache")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    if not args.sizes or min(args.sizes) < 1:
        raise SystemExit(f"--sizes must be positive batch sizes, got {args.sizes}")
    model_dir = resolve_model_dir(args.forward)
    model, meta = ForwardModel.from_pretrained(model_dir), read_model_config(model_dir)  # checks the model type
    tokenizer, _ = load_tokenizer(model.config.tokenizer_path, model.config.tokenizer_fingerprint)
    data, text_cfg = build_config(DataConfig, meta["data"]), build_config(TextEncoderConfig, meta["text"])
    inputs = make_inputs(model, data, args.split, text_cfg, args.cache_dir, tokenizer)
    n = min(args.windows, len(inputs))
    keep = (keys.IMAGES, TEXT_EMB)  # what a plan reads
    whole = {k: v for k, v in default_collate([inputs[j] for j in range(n)]).items() if k in keep}
    plans = {s: plans_in_batches(model, whole, s) for s in args.sizes}
    ref = plans[args.sizes[0]]
    # The reference plans' margins computed in chunks of every size: how far the batch moves them.
    margins = {
        size: torch.cat([greedy_margins(model, part, ref[s : s + size]) for s, part in chunks(whole, size)])
        for size in args.sizes
    }
    shift = {str(size): float((m - margins[args.sizes[0]]).abs().max()) for size, m in margins.items()}
    result = {
        "forward": str(model_dir),
        "split": args.split,
        "torch": torch.__version__,
        "threads": torch.get_num_threads(),
        **compare(plans, margins[args.sizes[0]]),
        "largest_margin_shift": {k: v for k, v in shift.items() if k != str(args.sizes[0])},
    }
    text = json.dumps(result, indent=2)
    print(text)
    if args.out:
        atomic_write_text(Path(args.out), text + "\n")


if __name__ == "__main__":
    main()
