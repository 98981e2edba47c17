# AMPLIFY's premise on the video testbed: motion learnt from more action-free video than the video
# model sees. Two forward models plan the tokens that the testbed's motion models (video_testbed.sh,
# trained on the 99 training play episodes of AVDC's 11 tasks, `corner` camera) are given:
#   own:  trained on exactly the video model's training episodes (configs/data/metaworld_play_avdc.yaml);
#   many: trained on those episodes and on the play episodes of 11 more Meta-World tasks
#         (configs/data/metaworld_play.yaml's files of $UNSEEN, `corner` camera): 187 training episodes
#         of 22 tasks, 11 of which the video model never saw.
# Both use the main job's tokenizer, the tiny preset and the same steps. The main job's forward model
# (expert demos of the 11 tasks) is the testbed's own `pred` row. Then, per seed of the testbed:
#   - `eval video` of the motion model on the testbed's held-out clips with each forward model;
#   - the same on the held-out play episodes of the 11 tasks the video model never saw, where only the
#     `many` forward model has seen the task (`unseen_many`; the main job's forward model beside it).
# The play files come from `data metaworld --config configs/data/metaworld_play.yaml` (39 tasks; its
# seeds depend on a task's place in that list, so the subset cannot be generated alone).
# Everything is skipped when its output exists, so a stopped run continues where it stopped.
#   bash scripts/experiments/video_premise.sh
set -e
cd "$(dirname "$0")/../.."
SEEDS=${SEEDS:-0 1}
OUT=${OUT:-runs/video/testbed}
FWD_STEPS=${FWD_STEPS:-1500}
DDPM=${DDPM:-24}
TOKENIZER=runs/main/tokenizer
PY=.venv/bin/amplify-wm
export OMP_NUM_THREADS=2 MUJOCO_GL=${MUJOCO_GL:-egl}
mkdir -p "$OUT" data runs/forward
# The data first (the testbed's and the many-task play data), then the forward models, then per seed
# the testbed's text-only and motion models (no warp models: their comparison is done) and evaluations.
[ -f data/metaworld_play_avdc/generation_report.json ] || \
  $PY data metaworld --config configs/data/metaworld_play_avdc.yaml --workers 2 > "$OUT/data.log" 2>&1
[ -d data/tracks/sim_play_avdc ] || $PY tracks --config configs/tracks/sim_play_avdc.yaml > "$OUT/tracks.log" 2>&1
UNSEEN=${UNSEEN:-box-close disassemble door-lock handle-pull-side peg-insert-side pick-out-of-hole pick-place plate-slide-back-side soccer sweep sweep-into}
for t in $UNSEEN; do
  [ -f data/metaworld_play/$t.hdf5 ] || { $PY data metaworld --config configs/data/metaworld_play.yaml --workers 2 \
    > "$OUT/data_play.log" 2>&1; break; }
done
MANY=data/premise_many  # the union, as links: the testbed's 11 task files and the unseen tasks' play files
if [ ! -f $MANY/.complete ]; then
  mkdir -p $MANY
  for f in data/metaworld_play_avdc/*.hdf5; do ln -sf "$(realpath "$f")" $MANY/; done
  for t in $UNSEEN; do ln -sf "$(realpath data/metaworld_play/$t.hdf5)" $MANY/; done
  touch $MANY/.complete
fi
[ -d data/tracks/sim_premise_many ] || $PY tracks --config configs/tracks/sim_play.yaml --data $MANY \
  --out_dir data/tracks/sim_premise_many > "$OUT/tracks_many.log" 2>&1
forward() {  # $1 out dir, rest: data switches
  local dir=$1; shift
  [ -f "$dir/model/model.safetensors" ] || /usr/bin/time -v $PY train forward --config configs/forward/tiny.yaml \
    --tokenizer $TOKENIZER --train.steps "$FWD_STEPS" --train.progress false --train.resume true \
    --train.save_every 250 --cache_dir "$OUT/cache" --out_dir "$dir" "$@" > "$dir.log" 2>&1
}
forward runs/forward/play_own --data.data data/metaworld_play_avdc --data.tracks data/tracks/sim_play_avdc \
  --data.views [corner]
forward runs/forward/play_many --data.data $MANY --data.tracks data/tracks/sim_premise_many --data.views [corner]
UNSEEN_LIST="[$(echo $UNSEEN | tr ' ' ,)]"
evaluate() {  # $1 motion model, $2 text-only model, $3 forward model, $4 output tag, rest: eval switches
  local motion=$1 text=$2 fwd=$3 tag=$4; shift 4
  local E="--checkpoint $motion --baseline $text --forward $fwd --controls true --clip_starts [0,16,32]"
  E="$E --cache_dir $OUT/cache"
  local out=$motion/eval_${tag}_ddim10.json
  [ -f "$out" ] || $PY eval video $E "$@" --sampler ddim --steps 10 --out "$out" > "${out%.json}.log" 2>&1
  out=$motion/eval_${tag}_ddpm100_$DDPM.json
  [ -f "$out" ] || $PY eval video $E "$@" --sampler ddpm --steps 100 --max_clips "$DDPM" --gif false \
    --out "$out" > "${out%.json}.log" 2>&1
}
for s in $SEEDS; do
  SEEDS=$s WARP=0 TRAIN_STEPS=1200 bash scripts/experiments/video_testbed.sh
  motion=$OUT/motion_s$s; text=$OUT/text_s$s
  evaluate "$motion" "$text" runs/forward/play_own own
  evaluate "$motion" "$text" runs/forward/play_many many
  U="--data.source metaworld --data.data $MANY --data.tracks data/tracks/sim_premise_many --data.views [corner]"
  evaluate "$motion" "$text" runs/forward/play_many unseen_many $U --data.tasks "$UNSEEN_LIST"
  evaluate "$motion" "$text" runs/main/forward unseen_main $U --data.tasks "$UNSEEN_LIST"
done
