# The video testbed: held-out play episodes whose motion the instruction and the first frame do not
# fix (configs/data/metaworld_play_avdc.yaml: AVDC's 11 tasks, expert actions + seeded noise 0.5).
# For each training seed in $SEEDS: the motion model (text + the true tracks' codes of $TOKENIZER)
# and the text-only model, the same preset ($CONFIG), steps and seed, trained side by side (one
# thread each); then `eval video` on the held-out play clips (windows from frames 0, 16 and 32), one
# sampler for every row of a table: DDIM-10 on every clip, DDPM-100 on $DDPM of them (evenly spread);
# rows: copy the first frame, text only, + predicted tokens ($FORWARD), + true tokens, + another clip's
# true tokens, each with its motion adherence. With WARP=1 (the default) a third model trains beside
# them: the motion model with `model.geometry warp` (tracks as geometry), evaluated alike.
# scripts/experiments/video_testbed_table.py then pairs the rows by clip and pools the seeds.
# Needs the main job's tokenizer and forward model (amplify-wm run --config configs/main.yaml), which
# saw expert demos of the same tasks, never this play data. Everything is skipped when its output
# exists, so a stopped run continues where it stopped.
#   bash scripts/experiments/video_testbed.sh
set -e
cd "$(dirname "$0")/../.."
SEEDS=${SEEDS:-0 1}
CONFIG=${CONFIG:-configs/video/tiny.yaml}
TRAIN_STEPS=${TRAIN_STEPS:-1200}
TOKENIZER=${TOKENIZER:-runs/main/tokenizer}
FORWARD=${FORWARD:-runs/main/forward}
DDPM=${DDPM:-24}
WARP=${WARP:-1}
OUT=${OUT:-runs/video/testbed}
PY=.venv/bin/amplify-wm
export OMP_NUM_THREADS=1 MUJOCO_GL=${MUJOCO_GL:-egl}
mkdir -p "$OUT" data
[ -f data/metaworld_play_avdc/generation_report.json ] || \
  $PY data metaworld --config configs/data/metaworld_play_avdc.yaml --workers 1 > "$OUT/data.log" 2>&1
[ -d data/tracks/sim_play_avdc ] || $PY tracks --config configs/tracks/sim_play_avdc.yaml > "$OUT/tracks.log" 2>&1
D="--data.data data/metaworld_play_avdc --data.tracks data/tracks/sim_play_avdc --data.views [corner]"
T="--train.steps $TRAIN_STEPS --train.progress false --train.resume true --train.eval_every 300 --train.save_every 100"
train() {  # $1 out dir, $2 seed, rest: model switches
  local dir=$1 seed=$2; shift 2
  [ -f "$dir/model/model.safetensors" ] || /usr/bin/time -v $PY train video --config "$CONFIG" $D $T \
    --train.seed "$seed" --cache_dir "$OUT/cache" --out_dir "$dir" "$@" > "$dir.log" 2>&1
}
evaluate() {  # $1 the motion-conditioned model's dir, $2 the text-only baseline's
  local E="--checkpoint $1 --baseline $2 --forward $FORWARD --controls true --clip_starts [0,16,32] --cache_dir $OUT/cache"
  local out=$1/eval_ddim10.json
  [ -f "$out" ] || OMP_NUM_THREADS=2 $PY eval video $E --sampler ddim --steps 10 --out "$out" > "${out%.json}.log" 2>&1
  out=$1/eval_ddpm100_$DDPM.json
  [ -f "$out" ] || OMP_NUM_THREADS=2 $PY eval video $E --sampler ddpm --steps 100 --max_clips "$DDPM" --gif false \
    --out "$out" > "${out%.json}.log" 2>&1
}
for s in $SEEDS; do
  motion=$OUT/motion_s$s; text=$OUT/text_s$s; warp=$OUT/warp_s$s
  train "$motion" "$s" --tokenizer "$TOKENIZER" & train "$text" "$s" --model.use_motion false --tokenizer null &
  [ "$WARP" = 1 ] && train "$warp" "$s" --tokenizer "$TOKENIZER" --model.geometry warp &
  wait
  for dir in "$motion" "$text"; do
    [ -f "$dir/model/model.safetensors" ] || { echo "training failed: see $dir.log"; exit 1; }
  done
  evaluate "$motion" "$text"
  if [ "$WARP" = 1 ]; then
    [ -f "$warp/model/model.safetensors" ] || { echo "training failed: see $warp.log"; exit 1; }
    evaluate "$warp" "$text"
  fi
done
