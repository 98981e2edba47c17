#!/usr/bin/env bash
# From nothing: the experiments dataset (first, on both cores), the experiments-scale world model
# (tokenizer, forward model, regression baseline, their held-out evaluations), in-distribution over
# 3 training seeds and few-shot k = 2's BC runs, on a 2-core machine in two lanes of one thread each:
#   lane 1: the regressor, then (once the tokenizer exists) BC of in_distribution_cpu_seeds.yaml and
#           the expert, the world model's evaluations, then BC of few_shot_cpu_seeds.yaml and its expert;
#   lane 2: the tokenizer, the forward model, then AMPLIFY of in_distribution_cpu_seeds.yaml.
# Each lane logs under logs/experiments_seeds/; every stage resumes or is skipped when run again.
#   bash scripts/experiments/experiments_world_model_and_seeds.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
export MUJOCO_GL=egl OMP_NUM_THREADS=1
AW=".venv/bin/amplify-wm"
T="/usr/bin/time -v"
L=logs/experiments_seeds
mkdir -p "$L"
rm -f "$L"/*.done
$T $AW data metaworld --config configs/data/metaworld_experiments.yaml --workers 2 > "$L/data.log" 2>&1
$T $AW tracks --config configs/tracks/sim_experiments.yaml > "$L/tracks.log" 2>&1
(
  $T $AW train regressor --config configs/regressor/experiments.yaml --train.progress false > "$L/regressor.log" 2>&1
  until [ -e "$L/tokenizer.done" ]; do sleep 30; done  # the experiment checks its frozen tokenizer first
  $T $AW experiment policy --config configs/experiments/in_distribution_cpu_seeds.yaml --only '["BC", "expert"]' > "$L/in_distribution_bc.log" 2>&1
  until [ -e "$L/forward.done" ]; do sleep 30; done
  $T $AW eval tokenizer --checkpoint runs/tokenizer/experiments > "$L/eval_tokenizer.log" 2>&1
  $T $AW eval forward --checkpoint runs/forward/experiments --baseline runs/regressor/experiments > "$L/eval_forward.log" 2>&1
  $T $AW experiment policy --config configs/experiments/few_shot_cpu_seeds.yaml --only '["BC", "expert"]' > "$L/few_shot_bc.log" 2>&1
) &
lane1=$!
$T $AW train tokenizer --config configs/tokenizer/experiments.yaml --train.progress false > "$L/tokenizer.log" 2>&1
touch "$L/tokenizer.done"
$T $AW train forward --config configs/forward/experiments.yaml --train.progress false > "$L/forward.log" 2>&1
touch "$L/forward.done"
$T $AW experiment policy --config configs/experiments/in_distribution_cpu_seeds.yaml --only '["AMPLIFY"]' > "$L/in_distribution_amplify.log" 2>&1
wait "$lane1"
# Both lanes' records in one table (every record reused).
$AW experiment policy --config configs/experiments/in_distribution_cpu_seeds.yaml > "$L/in_distribution_table.log" 2>&1
