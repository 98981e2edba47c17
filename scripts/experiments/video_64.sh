# The video comparison at 64 px (configs/video/experiments64.yaml): for each training seed in $SEEDS the AMPLIFY
# model and the text-only AVDC baseline (the same preset, steps and seed), resumable; then, per seed,
# on held-out episodes of the experiments dataset, the same episodes and noise for every condition:
#   - whole episodes by chained segments (copy / text / + predicted / + true / + another's), DDIM-10
#     on $EPISODES episodes, and DDPM-100 (AVDC's sampler) beside DDIM-10 on $DDPM of them;
#   - the clip: the windows from frames 0 and 8 of each episode, DDIM-10 on $CLIPS of them;
# and the tables over seeds (scripts/experiments/video_seeds.py).
# Everything is skipped when its output exists, so a stopped run continues where it stopped.
# STEP=N evaluates every model's checkpoint of step N instead of its final model (a run in progress).
# NAME names the run folders: runs/video/$NAME (seed 0), ${NAME}_s1, ${NAME}_text, ${NAME}_text_s1.
# The defaults are the sizes docs/RESULTS.md reports (33 episodes, 33 clips, DDPM-100 on 4 episodes);
# its step-1200 tables are NAME=experiments64_bf16 (the preset trains in bf16 autocast).
#   NAME=experiments64_bf16 SEEDS="0 1" bash scripts/experiments/video_64.sh
# TEXT_ONLY=1: only the text-only models, each scored alone (copy the first frame and text only, no
# forward model or tokenizer) on $DDPM whole episodes with DDPM-100: the text-only target's run.
#   TEXT_ONLY=1 DDPM=33 NAME=experiments64_bf16 SEEDS="0 1" bash scripts/experiments/video_64.sh
set -e
cd "$(dirname "$0")/../.."
SEEDS=${SEEDS:-0 1}
NAME=${NAME:-experiments64}
EPISODES=${EPISODES:-33}
DDPM=${DDPM:-4}
CLIPS=${CLIPS:-33}
T="--train.progress false --train.resume true"
PY=.venv/bin/amplify-wm
mkdir -p runs/video  # the logs sit beside the run folders
dir() { [ "$1" = 0 ] && echo "runs/video/$NAME$2" || echo "runs/video/$NAME$2_s$1"; }
model() { [ -n "$STEP" ] && echo "$1/checkpoints/step_$(printf %06d "$STEP")/model" || echo "$1/model"; }
tag=${STEP:+_step$STEP}
if [ -n "$TEXT_ONLY" ]; then
  for s in $SEEDS; do
    text=$(dir "$s" _text)
    [ -f "$text/model/model.safetensors" ] || /usr/bin/time -v $PY train video --config configs/video/experiments64.yaml \
      $T --train.seed "$s" --model.use_motion false --tokenizer null --out_dir "$text" > "$text.log" 2>&1
    mkdir -p "$text/eval"
    [ -f "$text/eval/episodes_ddpm100_$DDPM.json" ] || $PY eval video --checkpoint "$text/model" --baseline null \
      --episodes true --max_clips "$DDPM" --sampler ddpm --steps 100 --gif false \
      --out "$text/eval/episodes_ddpm100_$DDPM.json" > "$text/eval/episodes_ddpm100_$DDPM.log" 2>&1
  done
  exit 0
fi
for s in $SEEDS; do
  motion=$(dir "$s" ""); text=$(dir "$s" _text)
  if [ -z "$STEP" ]; then
    [ -f "$motion/model/model.safetensors" ] || /usr/bin/time -v $PY train video --config configs/video/experiments64.yaml \
      $T --train.seed "$s" --out_dir "$motion" > "$motion.log" 2>&1
    [ -f "$text/model/model.safetensors" ] || /usr/bin/time -v $PY train video --config configs/video/experiments64.yaml \
      $T --train.seed "$s" --model.use_motion false --tokenizer null --out_dir "$text" > "$text.log" 2>&1
  fi
  E="--checkpoint $(model "$motion") --baseline $(model "$text") --forward runs/forward/experiments --controls true"
  out=$motion/eval$tag
  mkdir -p "$out"
  [ -f "$out/episodes_ddim10.json" ] || $PY eval video $E --episodes true --max_clips "$EPISODES" --sampler ddim \
    --steps 10 --out "$out/episodes_ddim10.json" > "$out/episodes_ddim10.log" 2>&1
  [ -f "$out/episodes_ddpm100.json" ] || $PY eval video $E --episodes true --max_clips "$DDPM" --sampler ddpm --gif false \
    --steps 100 --out "$out/episodes_ddpm100.json" > "$out/episodes_ddpm100.log" 2>&1
  [ -f "$out/episodes_ddim10_same.json" ] || $PY eval video $E --episodes true --max_clips "$DDPM" --sampler ddim \
    --steps 10 --gif false --out "$out/episodes_ddim10_same.json" > "$out/episodes_ddim10_same.log" 2>&1
  [ -f "$out/clips_ddim10.json" ] || $PY eval video $E --max_clips "$CLIPS" --clip_starts "[0,8]" --sampler ddim --steps 10 \
    --out "$out/clips_ddim10.json" > "$out/clips_ddim10.log" 2>&1
done
for kind in episodes_ddim10 episodes_ddpm100 episodes_ddim10_same clips_ddim10; do
  files=$(for s in $SEEDS; do echo "$(dir "$s" "")/eval$tag/$kind.json"; done)
  .venv/bin/python scripts/experiments/video_seeds.py --evals $files --out "runs/video/${NAME}_seeds${tag}_$kind.json"
done
