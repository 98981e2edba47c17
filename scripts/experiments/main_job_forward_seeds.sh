#!/usr/bin/env bash
# The main job's forward model and regression baseline over training seeds: each seed's pair is
# trained with the finished main job's own configs (its data, tokenizer and steps), then scored by
# `eval forward` on the held-out episodes. Seed 0 is the main job's own pair.
#   bash scripts/experiments/main_job_forward_seeds.sh [MAIN_RUN=runs/main] [OUT=runs/main_seeds] [SEEDS="1 2"]
# Writes OUT/seed<s>/{forward,regressor}/ and OUT/seed<s>/eval_forward_val.json; a model whose
# folder is complete (model/config.json) is not trained again.
set -euo pipefail
cd "$(dirname "$0")/../.."
RUN=${1:-runs/main}
OUT=${2:-runs/main_seeds}
SEEDS=${3:-"1 2"}
for s in $SEEDS; do
  for kind in forward regressor; do
    if [ ! -f "$OUT/seed$s/$kind/model/config.json" ]; then
      .venv/bin/amplify-wm train "$kind" --config "$RUN/$kind/config.yaml" --train.seed "$s" \
        --out_dir "$OUT/seed$s/$kind" --train.progress false
    fi
  done
  .venv/bin/amplify-wm eval forward --checkpoint "$OUT/seed$s/forward" --baseline "$OUT/seed$s/regressor" \
    --cache_dir "$RUN/cache" --out "$OUT/seed$s/eval_forward_val.json" --gif false
done
