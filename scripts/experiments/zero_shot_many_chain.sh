#!/usr/bin/env bash
# The many-task zero-shot curve (configs/experiments/zero_shot_many_cpu.yaml) from the
# repository alone, on two cores: the experiments tokenizer if it is missing, the many-task data and
# its sim tracks, then the experiment split over two one-thread processes into one out_dir (AMPLIFY
# with its forward model on all 49 tasks' videos; BC and the expert), the whole table, and the offline
# diagnosis per point. About 4 h here (RESULTS: data 39 min, tracks 6 min, forward 63 min, AMPLIFY
# about 23 min and BC 26 min per point, evaluations 6-10 min). Every step resumes where it stopped,
# so run it again after a stop. Logs in runs/logs/.
#   bash scripts/experiments/zero_shot_many_chain.sh
set -euo pipefail
source "$(dirname "$0")/zero_shot_many_env.sh"  # cd to the repository; amp, exp, logs, step

if [ ! -f runs/tokenizer/experiments/model/config.json ]; then
  step "the experiments dataset, its tracks and tokenizer"
  $amp data metaworld --config configs/data/metaworld_experiments.yaml --workers 2 > "$logs/data_experiments.log" 2>&1
  $amp tracks --config configs/tracks/sim_experiments.yaml > "$logs/tracks_experiments.log" 2>&1
  $amp train tokenizer --config configs/tokenizer/experiments.yaml > "$logs/tokenizer_experiments.log" 2>&1
fi
step "the many-task dataset (50 v3 tasks x 20 demos) and its sim tracks"
$amp data metaworld --config configs/data/metaworld_all.yaml --workers 2 > "$logs/data_metaworld_all.log" 2>&1
$amp tracks --config configs/tracks/sim_all.yaml > "$logs/tracks_sim_all.log" 2>&1
step "the experiment: AMPLIFY in one process, BC and the expert in the other"
$amp experiment policy --config "$exp" --only '["BC", "expert"]' > "$logs/zero_shot_many_bc.log" 2>&1 &
bc=$!
$amp experiment policy --config "$exp" --only '["AMPLIFY"]' > "$logs/zero_shot_many_amplify.log" 2>&1
wait "$bc"
$amp experiment policy --config "$exp" > "$logs/zero_shot_many.log" 2>&1
step "the offline diagnosis per point"
bash scripts/experiments/zero_shot_curve_diagnosis.sh > "$logs/zero_shot_many_diagnosis.log" 2>&1
step "done: runs/experiments/zero_shot_many_cpu/results.md, results.png, diagnosis_*.json"
