#!/usr/bin/env bash
# Offline, per point of the zero-shot curve (configs/experiments/zero_shot_many_cpu.yaml): the action
# error of AMPLIFY (true codes / plans / zero-motion codes) and BC on the 10 held-out tasks and on the
# training tasks' validation episodes, against the number of inverse-training tasks. Run after the
# experiment; each point reads its two models from the run records.
#   OMP_NUM_THREADS=1 bash scripts/experiments/zero_shot_curve_diagnosis.sh   # MAX_WINDOWS=40 by default
set -euo pipefail
cd "$(dirname "$0")/../.."
exp=configs/experiments/zero_shot_many_cpu.yaml
runs=runs/experiments/zero_shot_many_cpu/runs
for n in ${POINTS:-5 10 20 39}; do
  out=runs/experiments/zero_shot_many_cpu/diagnosis_$n.json
  [ -f "$out" ] && { echo "$out: done"; continue; }
  inverse=$(.venv/bin/python -c "import json; print(json.load(open('$runs/amplify_$n.json'))['inverse'])")
  bc=$(.venv/bin/python -c "import json; print(json.load(open('$runs/bc_$n.json'))['inverse'])")
  .venv/bin/python scripts/experiments/zero_shot_diagnosis.py --experiment "$exp" --inverse "$inverse" --bc "$bc" \
    --max-windows "${MAX_WINDOWS:-40}" --out "$out"
done
