# The world model of the libero_object experiments from nothing, resumable: the
# scripted-expert demos, their `sim` tracks, the tokenizer, and the forward model, each skipped when
# its output exists (a stopped step continues: `data libero` and `tracks` keep finished files, the trainers
# resume from their newest checkpoint). FORWARD_STEPS > 1200 trains the longer forward model beside
# the 1200-step one the experiment configs use (docs/RESULTS.md, the libero_object experiments: the
# plans, not the inverse model, limited AMPLIFY there), into runs/forward/libero_object_$FORWARD_STEPS, with the same
# held-out token accuracy every 400 steps: the learning curve.
#   FORWARD_STEPS=4800 bash scripts/experiments/libero_object_world_model.sh
# WORKERS (default 1) sets the processes of `data libero` and `tracks`; 2 when nothing else runs on two cores.
set -e
cd "$(dirname "$0")/../.."
export MUJOCO_GL=${MUJOCO_GL:-egl} OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
PY=.venv/bin/amplify-wm
FORWARD_STEPS=${FORWARD_STEPS:-1200}
WORKERS=${WORKERS:-1}
T="--train.progress false --train.resume true"
mkdir -p logs
$PY data libero --suite libero_object --episodes 10 --out_dir data/libero_object --workers "$WORKERS" >> logs/data_libero_object.log 2>&1
$PY tracks --source libero --data data/libero_object --tracker sim --out_dir data/tracks/libero_object_sim \
  --workers "$WORKERS" >> logs/tracks_libero_object.log 2>&1
[ -f runs/tokenizer/libero_object/model/model.safetensors ] || /usr/bin/time -v $PY train tokenizer \
  --config configs/tokenizer/libero_object.yaml $T >> logs/tokenizer_libero_object.log 2>&1
if [ "$FORWARD_STEPS" = 1200 ]; then out=runs/forward/libero_object; else out=runs/forward/libero_object_$FORWARD_STEPS; fi
[ -f "$out/model/model.safetensors" ] || /usr/bin/time -v $PY train forward --config configs/forward/libero_object.yaml \
  $T --train.steps "$FORWARD_STEPS" --out_dir "$out" >> "logs/$(basename "$out").log" 2>&1
