"""Control-step latency of the AMPLIFY policy at batch 1 on CPU, printed as JSON.

    OMP_NUM_THREADS=2 .venv/bin/python benchmarks/bench_policy.py

For each size - ``tiny`` (configs/{tokenizer,forward,inverse}/tiny.yaml) and ``paper``
(configs/{tokenizer,forward,inverse}/paper.yaml) - and a behaviour-cloning bundle at ``tiny``:

1. Stages with seeded random weights, built from the presets' model configs with the fields the
   stages derive filled as they fill them (``derive_field``: text_dim from the text encoder;
   codebook_size / code_length / code_dim from the tokenizer; proprio_dim / action_dim from the
   data; tokenizer and forward fingerprints), saved to a temporary directory as the trainer saves
   them (``config.json`` with the data and text configs), assembled by ``save_bundle`` and loaded by
   ``AmplifyPolicy.from_pretrained``.
2. ``select_action(obs)`` timed over ``--steps`` control steps after ``--warmup`` ones; each
   observation is fresh random uint8 frames of the bundle's cameras and image size, a random
   proprio vector and one instruction. The parts are timed in the same calls, by wrapping the
   policy's own objects: the text-embedding lookup, ``forward.generate`` (KV-cached greedy plan;
   its image encoder separately), ``tokenizer.decode`` (the plan's tracks, kept for videos),
   ``inverse.predict`` (its image encoder separately) and the ensembler update; ``other`` is the
   rest (observation checks, stacking frames).
3. Parameters per stage, the control rate against the paper's 20 Hz, and peak RSS. Each case runs
   in its own process, so its peak RSS is its own (building and saving the stages included).

ImageNet ResNet-18 weights are not on this machine; the image encoders are built with
``vision_weights none``, which has the same cost. The paper's text encoder (T5-small) is not
either: the paper bundle records ``t5`` and runs with a stand-in 512-d encoder. That does not move
the control step: the policy caches each instruction's embedding in memory
(``TextEmbeddingCache``), so only the first step of an instruction encodes it - reported as
``first_step_ms`` (the real MiniLM at ``tiny``).
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import hashlib
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from amplify_wm.commands.forward import TrainForwardConfig  # noqa: E402
from amplify_wm.commands.tokenizer import TrainTokenizerConfig, with_view_names  # noqa: E402
from amplify_wm.config import derive_field, load_config, to_dict  # noqa: E402
from amplify_wm.models.encoders import WeightsUnavailable, make_text_encoder  # noqa: E402
from amplify_wm.models.forward import ForwardModel  # noqa: E402
from amplify_wm.models.tokenizer import MotionTokenizer  # noqa: E402
from amplify_wm.pretrained import bind_tokenizer, fingerprint  # noqa: E402
from policy.bundle import save_bundle  # noqa: E402
from policy.inverse import InverseDynamics  # noqa: E402
from policy.runtime import AmplifyPolicy  # noqa: E402
from policy.train import TrainInverseConfig  # noqa: E402

CASES = ("tiny", "tiny_bc", "paper")
PAPER_HZ = 20.0  # the paper's (and the data's) control rate: 80 Hz simulator / frame_stride 4
# (proprio_dim, action_dim) of each data source: Meta-World hand xyz + gripper / xyz delta +
# gripper; LIBERO 7 joints + 2 gripper / 6-DoF delta + gripper (amplify_wm/data/libero.py).
LOW_DIMS = {"metaworld": (4, 4), "libero": (9, 7)}
TEXT_DIMS = {"minilm": 384, "t5": 512}  # when the encoder's weights are not here to ask
INSTRUCTION = "pick up the red block and place it in the bin"


def median(xs):
    return float(np.median(xs))


def p90(xs):
    return float(np.percentile(xs, 90))


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


class StandInTextEncoder:
    """A deterministic vector per instruction, for a text encoder whose weights are not here."""

    device = torch.device("cpu")

    def __init__(self, dim: int):
        self.dim = dim
        self.signature = f"bench-stand-in|dim={dim}"

    def encode(self, texts: list[str]) -> torch.Tensor:
        seeds = [int(hashlib.sha256(t.encode()).hexdigest()[:8], 16) for t in texts]
        return torch.stack([torch.randn(self.dim, generator=torch.Generator().manual_seed(s)) for s in seeds])


# ---------------------------------------------------------------------- stages, as the stages build them
def no_pretrained(vision_cfg):
    return dataclasses.replace(vision_cfg, vision_weights="none")  # ImageNet weights are not on this machine


def build_stages(
    size: str, root: Path, use_codes: bool, world: tuple[Path, Path] | None = None
) -> tuple[dict[str, Path | None], bool]:
    """Seeded random tokenizer / forward / inverse model dirs under ``root`` (tokenizer and forward
    only when ``use_codes``); also whether the text encoder's weights are here. ``world`` =
    (tokenizer, forward) model dirs of trained models to use instead of random ones (the inverse
    model is then built against them)."""
    torch.manual_seed(0)
    tok_cfg = with_view_names(load_config(TrainTokenizerConfig, ROOT / f"configs/tokenizer/{size}.yaml"))
    inv_cfg = load_config(TrainInverseConfig, ROOT / f"configs/inverse/{size}.yaml")
    dirs: dict[str, Path | None] = {"tokenizer": None, "forward": None}
    text_here = True
    if world is not None and use_codes:  # trained tokenizer and forward model
        dirs["tokenizer"], dirs["forward"] = (Path(d) for d in world)
        tok = MotionTokenizer.from_pretrained(dirs["tokenizer"])
        tok_fp = fingerprint(dirs["tokenizer"])
    else:
        # 1. Tokenizer (saved as the trainer saves it: the data config next to the model config).
        tok = MotionTokenizer(tok_cfg.model)
    if use_codes and world is None:
        dirs["tokenizer"] = tok.save_pretrained(root / "tokenizer", extra={"data": to_dict(tok_cfg.data)})
        tok_fp = fingerprint(dirs["tokenizer"])
        # 2. Forward model: train_forward's derived fields.
        fwd_cfg = load_config(TrainForwardConfig, ROOT / f"configs/forward/{size}.yaml")
        try:
            text_dim = make_text_encoder(fwd_cfg.text).dim  # as train_forward asks it
        except WeightsUnavailable:
            text_here, text_dim = False, TEXT_DIMS[fwd_cfg.text.name]
        m = fwd_cfg.model
        m = dataclasses.replace(m, cond=derive_field(no_pretrained(m.cond), "text_dim", text_dim, "model.cond"))
        m = bind_tokenizer(m, tok, tok_fp, dirs["tokenizer"], fwd_cfg.data.sample_views, fwd_cfg.data.horizon)
        fwd = ForwardModel(m)
        if m.code_inputs == "tokenizer":
            fwd.set_code_table(tok.code_table())
        dirs["forward"] = fwd.save_pretrained(
            root / "forward", extra={"data": to_dict(fwd_cfg.data), "text": to_dict(fwd_cfg.text)}
        )
        del fwd
    # 3. Inverse model: the stage's _model_config (dims from the data, codes from the tokenizer),
    #    phase 2's forward fingerprint, and the normalisation statistics of `action_norm none`.
    m = dataclasses.replace(inv_cfg.model, vision=no_pretrained(inv_cfg.model.vision), use_codes=use_codes)
    proprio_dim, action_dim = LOW_DIMS[inv_cfg.data.source]
    m = derive_field(m, "proprio_dim", proprio_dim, "model")
    m = derive_field(m, "action_dim", action_dim, "model")
    if use_codes:
        m = bind_tokenizer(m, tok, tok_fp, dirs["tokenizer"], inv_cfg.data.sample_views, inv_cfg.data.horizon)
        m = dataclasses.replace(m, forward_path=str(dirs["forward"]), forward_fingerprint=fingerprint(dirs["forward"]))
    inv = InverseDynamics(m)
    inv.set_normalization(
        torch.zeros(proprio_dim), torch.ones(proprio_dim), -torch.ones(action_dim), torch.ones(action_dim)
    )
    if use_codes:
        inv.set_code_table(tok.code_table())
    dirs["inverse"] = inv.save_pretrained(root / "inverse", extra={"data": to_dict(inv_cfg.data), "phase": 2})
    del inv, tok
    gc.collect()
    return dirs, text_here


# ---------------------------------------------------------------------- timing the parts in the real step
class PartTimer:
    """Wraps bound methods of the policy's objects; the seconds each spent in the current step."""

    def __init__(self):
        self.now: dict[str, float] = {}

    def wrap(self, obj, method: str, name: str) -> None:
        inner = getattr(obj, method)

        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return inner(*args, **kwargs)
            finally:
                self.now[name] = self.now.get(name, 0.0) + time.perf_counter() - t0

        setattr(obj, method, timed)  # an instance attribute shadows the method (nn.Module allows it)


def observations(policy: AmplifyPolicy, n: int) -> list[dict]:
    g = np.random.default_rng(0)
    h, w = policy.image_size
    return [
        {
            "images": {c: g.integers(0, 256, (1, h, w, 3), dtype=np.uint8) for c in policy.cameras},
            "proprio": g.standard_normal((1, policy.proprio_dim)).astype(np.float32),
            "instruction": [INSTRUCTION],
        }
        for _ in range(n)
    ]


def parameters(module: torch.nn.Module, vision_prefix: str | None = None) -> dict:
    total = sum(p.numel() for p in module.parameters())
    out = {"total": total}
    if vision_prefix is not None:
        vision = sum(p.numel() for n, p in module.named_parameters() if n.startswith(vision_prefix))
        out.update(image_encoder=vision, rest=total - vision)
    return out


def build_policy(case: str, size: str, use_codes: bool, out: dict) -> tuple[AmplifyPolicy, bool]:
    """Stages, bundle, policy (``out`` gets the bundle's size and the build and load seconds); also
    whether the text encoder's weights are here."""
    with tempfile.TemporaryDirectory(prefix=f"bench_policy_{case}_") as tmp:
        t0 = time.perf_counter()
        dirs, text_here = build_stages(size, Path(tmp) / "stages", use_codes)
        bundle = save_bundle(Path(tmp) / "bundle", dirs["tokenizer"], dirs["forward"], dirs["inverse"])
        for d in dirs.values():
            if d is not None:
                shutil.rmtree(d)  # the bundle holds copies: one on disk at a time
        out["bundle_mb"] = sum(f.stat().st_size for f in bundle.rglob("*") if f.is_file()) / 2**20
        text_encoder = None
        if use_codes and not text_here:
            text_cfg = json.loads((bundle / "bundle.json").read_text())["text"]
            text_encoder = StandInTextEncoder(TEXT_DIMS[text_cfg["name"]])
        t1 = time.perf_counter()
        policy = AmplifyPolicy.from_pretrained(bundle, text_encoder=text_encoder)
        out["build_and_save_s"] = t1 - t0
        out["load_s"] = time.perf_counter() - t1
    # The weights are in memory now; the temporary directory (bundle included) is gone.
    return policy, text_here


def describe(policy: AmplifyPolicy, use_codes: bool, text_here: bool) -> dict:
    """The policy's text encoder, inputs, outputs and parameters per stage."""
    out: dict = {}
    out["text_encoder"] = (
        None
        if not use_codes
        else f"{policy.desc['text']['name']} ({'real' if text_here else 'stand-in: weights not here'})"
    )
    out["text_embedding_cached"] = use_codes  # TextEmbeddingCache in the policy: one encode per instruction
    out["cameras"], out["image_size"] = policy.cameras, list(policy.image_size)
    out["chunk_size"], out["proprio_dim"], out["action_dim"] = policy.chunk_size, policy.proprio_dim, policy.action_dim
    out["parameters"] = {"inverse": parameters(policy.inverse, "vision.")}
    if use_codes:
        out["parameters"]["forward"] = parameters(policy.forward, "cond.vision.")
        out["parameters"]["tokenizer"] = parameters(policy.tokenizer)
        out["codes_per_plan"] = policy.forward.config.code_length
    out["parameters"]["all_stages"] = sum(v["total"] for v in out["parameters"].values())
    return out


def time_steps(policy: AmplifyPolicy, use_codes: bool, n: int) -> tuple[list, list, list]:
    """``n`` control steps: the wall and CPU seconds of each ``select_action`` and of its parts."""
    timer = PartTimer()
    if use_codes:
        timer.wrap(policy._text, "get", "text_embedding")
        timer.wrap(policy.forward, "generate", "plan_forward_generate")
        timer.wrap(policy.forward.cond, "image_tokens", "plan_image_encoder")
        timer.wrap(policy.tokenizer, "decode", "plan_decode_tracks")
    timer.wrap(policy.inverse, "predict", "inverse_predict")
    timer.wrap(policy.inverse, "image_tokens", "inverse_image_encoder")
    timer.wrap(policy.executor, "update", "ensembler_update")
    obs = observations(policy, n)
    policy.reset(n_envs=1)
    totals, cpu, parts, actions = [], [], [], []
    for o in obs:
        timer.now = {}
        t0, c0 = time.perf_counter(), time.process_time()
        action = policy.select_action(o)
        totals.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        parts.append(timer.now)
        actions.append(action)
    assert tuple(actions[-1].shape) == (1, policy.action_dim) and torch.isfinite(torch.cat(actions)).all()
    return totals, cpu, parts


def summarise(totals: list, cpu: list, parts: list, steps: int, warmup: int) -> dict:
    """Milliseconds per step and per part, and the control rate against the paper's."""
    run_total, run_parts = totals[warmup:], parts[warmup:]
    ms = 1000.0
    out: dict = {"first_step_ms": ms * totals[0]}  # the instruction's embedding is encoded here, once
    out["steps_timed"], out["warmup_steps"] = steps, warmup
    out["select_action_ms"] = {
        "median": ms * median(run_total),
        "p90": ms * p90(run_total),
        "min": ms * min(run_total),
        "max": ms * max(run_total),
    }
    # CPU seconds of this process per step (all its threads): less moved by other jobs than wall time.
    out["select_action_cpu_ms_median"] = ms * median(cpu[warmup:])
    split = {}
    for name in dict.fromkeys(k for p in run_parts for k in p):  # a step may skip a part: the policy
        xs = [p.get(name, 0.0) for p in run_parts]  # decodes only plans it has not decoded before
        split[name] = {"median": ms * median(xs), "p90": ms * p90(xs)}
    top = ("text_embedding", "plan_forward_generate", "plan_decode_tracks", "inverse_predict", "ensembler_update")
    other = [t - sum(p.get(k, 0.0) for k in top) for t, p in zip(run_total, run_parts)]
    split["other"] = {"median": ms * median(other), "p90": ms * p90(other)}
    out["split_ms"] = split
    out["split_note"] = (
        "plan_image_encoder is inside plan_forward_generate; inverse_image_encoder inside "
        "inverse_predict; plan_decode_tracks only fills policy.last_tracks (videos), the "
        "inverse model does not read it"
    )
    hz = 1.0 / median(run_total)
    out["control_hz"] = {
        "median": hz,
        "p90_step": 1.0 / p90(run_total),
        "paper_hz": PAPER_HZ,
        "over_paper": hz / PAPER_HZ,
        "meets_paper_at_p90": 1.0 / p90(run_total) >= PAPER_HZ,
    }
    return out


def bench_case(case: str, steps: int, warmup: int) -> dict:
    size, use_codes = case.removesuffix("_bc"), not case.endswith("_bc")
    out: dict = {
        "case": case,
        "kind": "amplify" if use_codes else "bc",
        "configs": [f"configs/{s}/{size}.yaml" for s in (("tokenizer", "forward") if use_codes else ())]
        + [f"configs/inverse/{size}.yaml"],
    }
    # 1. Stages, bundle, policy.
    policy, text_here = build_policy(case, size, use_codes, out)
    out.update(describe(policy, use_codes, text_here))
    # 2. The parts, timed inside the real select_action.
    totals, cpu, parts = time_steps(policy, use_codes, warmup + steps)
    # 3. Summaries (ms).
    out.update(summarise(totals, cpu, parts, steps, warmup))
    out["rss_mb_after_run"] = rss_mb()
    out["peak_rss_mb"] = peak_rss_mb()  # this process: building, saving, loading and running
    return out


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--cases", nargs="+", choices=CASES, default=list(CASES), help="what to time (default: all)")
    parser.add_argument("--steps", type=int, default=20, help="timed control steps per case (default 20)")
    parser.add_argument("--warmup", type=int, default=3, help="untimed control steps first (default 3)")
    parser.add_argument("--child", choices=CASES, help=argparse.SUPPRESS)  # one case in this process
    args = parser.parse_args()
    if args.steps < 1 or args.warmup < 1:
        parser.error("--steps and --warmup must be >= 1 (the first step encodes the instruction)")
    if args.child:
        print(json.dumps(bench_case(args.child, args.steps, args.warmup)))
        return
    load_before = os.getloadavg()
    cases = []
    for case in args.cases:  # one process per case: its own peak RSS, its memory returned after
        cmd = [sys.executable, __file__, "--child", case, "--steps", str(args.steps), "--warmup", str(args.warmup)]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode:
            sys.stderr.write(proc.stderr)
            raise SystemExit(f"bench_policy: case {case} failed (exit {proc.returncode})")
        cases.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    result = {
        "command": "OMP_NUM_THREADS="
        + os.environ.get("OMP_NUM_THREADS", "<unset>")
        + " "
        + " ".join([".venv/bin/python", "benchmarks/bench_policy.py", *sys.argv[1:]]),
        "machine": {
            "torch_threads": torch.get_num_threads(),
            "omp_num_threads": os.environ.get("OMP_NUM_THREADS"),
            "cpus": os.cpu_count(),
            "cuda": torch.cuda.is_available(),
            "torch": torch.__version__,
            "loadavg_before": [round(x, 2) for x in load_before],
            "loadavg_after": [round(x, 2) for x in os.getloadavg()],
            "note": "shared machine, other jobs running: latencies are upper bounds of an idle one",
        },
        "device": "cpu",
        "batch": 1,
        "execution": "temporal ensembling (a new chunk every step, decay 0.01), greedy KV-cached plan",
        "cases": cases,
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
