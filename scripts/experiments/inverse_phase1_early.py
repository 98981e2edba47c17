"""Phase 1 of an experiment's AMPLIFY runs while its forward model trains in another process.

AMPLIFY's inverse model trains in two phases (policy/train.py): phase 1 on the tokenizer's codes of
the true tracks, which needs no forward model, then phase 2 on the forward model's plans. This
script trains phase 1 of the named runs into the very stage folders the experiment will use
(``<stages_dir>/inverse/<key>/phase1``). When ``amplify-wm experiment policy`` later reaches such a
run, ``train_inverse`` finds phase 1 finished at ``train.steps`` and trains only phase 2, so the
result is the one the experiment alone gives; the two cores just work at the same time.

Start it after the tokenizer and the data exist, and before the experiment reaches these runs (a
phase 1 the experiment finds unfinished it would resume in parallel with this script).

  OMP_NUM_THREADS=1 .venv/bin/python scripts/experiments/inverse_phase1_early.py \
      configs/experiments/zero_shot_many_cpu.yaml amplify_39 amplify_20
"""

import argparse
import dataclasses
import logging
import time

from amplify_wm.config import load_config
from policy.experiments import ExperimentConfig, plan_experiment
from policy.train import train_inverse


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("experiment", help="an `experiment policy` preset")
    parser.add_argument("runs", nargs="+", help="names of its AMPLIFY runs, in the order to train them")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    runs = {r.spec.name: r for r in plan_experiment(load_config(ExperimentConfig, args.experiment))[0]}
    unknown = [n for n in args.runs if n not in runs]
    if unknown:
        raise SystemExit(f"runs {unknown} are not in {args.experiment} (its runs: {sorted(runs)})")
    not_amplify = [n for n in args.runs if runs[n].forward is None]
    if not_amplify:
        raise SystemExit(f"runs {not_amplify} plan with no forward model: their one phase is the experiment's own")
    for name in args.runs:
        inverse = dataclasses.replace(runs[name].inverse, finetune_steps=0, forward=None)
        t0 = time.perf_counter()
        print(f"{name}: phase 1 into {inverse.out_dir}", flush=True)
        train_inverse(inverse)
        print(f"{name}: phase 1 done in {time.perf_counter() - t0:.0f} s", flush=True)


if __name__ == "__main__":
    main()
