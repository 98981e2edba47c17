#!/usr/bin/env bash
# The main job's forward model and regression baseline over training seeds: each seed's pair is
# trained with the finished main job's own configs (its data, tokenizer and steps), then scored by
# `eval forward` on the held-out episodes. Seed 0 is the main job's own pair.
#   bash scripts/experiments/main_job_forward_seeds.sh [MAIN_RUN=runs/main] [OUT=runs/main_seeds] [SEEDS="1 2"]
# FORWARD_ARGS holds switches for the forward model only (a variant, e.g. "--train.ema true
# --train.ema_decay 0.99"); REGRESSOR_DIR=<dir> scores every seed against that folder's regressors
# (<dir>/seed<s>/regressor) instead of training them again, so a variant shares its baseline's.
# Writes OUT/seed<s>/{forward,regressor}/ and OUT/seed<s>/eval_forward_val.json; a model whose
# folder is complete (model/config.json) is not trained again.
set -euo pipefail
cd "$(dirname "$0")/../.."
RUN=${1:-runs/main}
OUT=${2:-runs/main_seeds}
SEEDS=${3:-"1 2"}
read -r -a FORWARD_EXTRA <<< "${FORWARD_ARGS:-}"
for s in $SEEDS; do
  if [ ! -f "$OUT/seed$s/forward/model/config.json" ]; then
    .venv/bin/amplify-wm train forward --config "$RUN/forward/config.yaml" --train.seed "$s" \
      --out_dir "$OUT/seed$s/forward" --train.progress false "${FORWARD_EXTRA[@]}"
  fi
  regressor=${REGRESSOR_DIR:-$OUT}/seed$s/regressor
  if [ ! -f "$regressor/model/config.json" ]; then
    .venv/bin/amplify-wm train regressor --config "$RUN/regressor/config.yaml" --train.seed "$s" \
      --out_dir "$regressor" --train.progress false
  fi
  .venv/bin/amplify-wm eval forward --checkpoint "$OUT/seed$s/forward" --baseline "$regressor" \
    --cache_dir "$RUN/cache" --out "$OUT/seed$s/eval_forward_val.json" --gif false
done
