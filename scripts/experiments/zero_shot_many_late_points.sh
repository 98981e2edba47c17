#!/usr/bin/env bash
# The zero-shot curve's (configs/experiments/zero_shot_many_cpu.yaml) missing points, AMPLIFY at 20 and
# 39 training tasks, with BC at 39 tasks, the expert and the offline diagnosis at 39 beside them, in
# under 3 h on two cores from the repository alone. What zero_shot_many_chain.sh runs in one line,
# here laid out over two one-thread processes so both cores work throughout:
#   A (experiments data -> tracks -> tokenizer) beside B (many-task data -> tracks); then
#   X (forward model on all 49 tasks' videos -> amplify_39's phase 2 and evaluation) beside
#   Y (phase 1 of amplify_39 and amplify_20 -> expert -> bc_39), and Z (amplify_20's phase 2 and
#   evaluation, once X's forward model is complete: for a while three processes share the two cores,
#   as the forward model trains in about 35 min, not the 63 of the earlier session); then the table
#   and the diagnosis at 39 tasks.
# Every step resumes where it stopped. Logs in runs/logs/.
#   bash scripts/experiments/zero_shot_many_late_points.sh
set -euo pipefail
source "$(dirname "$0")/zero_shot_many_env.sh"  # cd to the repository; amp, exp, logs, step
step "A: experiments data, tracks, tokenizer  ||  B: many-task data and tracks"
(
  if [ ! -f runs/tokenizer/experiments/model/config.json ]; then
    /usr/bin/time -v $amp data metaworld --config configs/data/metaworld_experiments.yaml --workers 2 > "$logs/data_experiments.log" 2>&1
    echo "$(date +%H:%M:%S) A: experiments data done"
    /usr/bin/time -v $amp tracks --config configs/tracks/sim_experiments.yaml > "$logs/tracks_experiments.log" 2>&1
    echo "$(date +%H:%M:%S) A: experiments tracks done"
    /usr/bin/time -v $amp train tokenizer --config configs/tokenizer/experiments.yaml > "$logs/tokenizer_experiments.log" 2>&1
  fi
  echo "$(date +%H:%M:%S) A: tokenizer done"
) &
a=$!
/usr/bin/time -v $amp data metaworld --config configs/data/metaworld_all.yaml --workers 2 > "$logs/data_metaworld_all.log" 2>&1
step "B: many-task data done"
/usr/bin/time -v $amp tracks --config configs/tracks/sim_all.yaml > "$logs/tracks_sim_all.log" 2>&1
step "B: many-task tracks done"
wait "$a"
step "X: forward model, then amplify_39 (phase 2, evaluation)  ||  Y: phase 1 of amplify_39 and amplify_20, expert"
/usr/bin/time -v $amp experiment policy --config "$exp" --only '["amplify_39"]' > "$logs/zs_amplify_39.log" 2>&1 &
x=$!
/usr/bin/time -v .venv/bin/python scripts/experiments/inverse_phase1_early.py "$exp" amplify_39 amplify_20 > "$logs/prebuild_phase1.log" 2>&1
step "Y: phase 1 done"
/usr/bin/time -v $amp experiment policy --config "$exp" --only '["expert"]' > "$logs/zs_expert.log" 2>&1
step "Y: expert done"
(
  until grep -qs '"complete": true' runs/experiments/stages_many/forward/*/stage.json; do sleep 30; done
  echo "$(date +%H:%M:%S) Z: forward complete; amplify_20"
  /usr/bin/time -v $amp experiment policy --config "$exp" --only '["amplify_20"]' > "$logs/zs_amplify_20.log" 2>&1
  echo "$(date +%H:%M:%S) Z: amplify_20 done"
) &
z=$!
/usr/bin/time -v $amp experiment policy --config "$exp" --only '["bc_39"]' > "$logs/zs_bc_39.log" 2>&1
step "Y: bc_39 done"
wait "$z"
wait "$x"
step "X: amplify_39 done"
$amp experiment policy --config "$exp" --only '["amplify_20", "amplify_39", "bc_39", "expert"]' > "$logs/zs_table.log" 2>&1
step "table written; the offline diagnosis at 39 tasks"
POINTS=39 bash scripts/experiments/zero_shot_curve_diagnosis.sh > "$logs/zs_diagnosis_39.log" 2>&1
step "done"
