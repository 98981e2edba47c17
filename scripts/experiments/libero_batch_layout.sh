# Does a LIBERO episode's outcome depend on its start alone, or also on where it sits in a batch?
# The scripted expert (deterministic given the scene) from the same 20 starts of libero_spatial
# (tasks 0 and 4: the cabinet and stove are fixtures LIBERO re-samples at every reset; task 4's bowl
# sits in the cabinet's drawer), the paper's 500 steps, in three batch layouts: one episode at a time
# in one worker, 4 environments stepped together in one worker, and 4 together over 2 workers.
# scripts/experiments/libero_batch_layout_table.py then compares success and the step of success
# per start. Each layout is skipped when its results exist.
#   MUJOCO_GL=egl bash scripts/experiments/libero_batch_layout.sh
set -e
cd "$(dirname "$0")/../.."
OUT=${OUT:-runs/libero_batch_layout}
PY=.venv/bin/amplify-wm
export OMP_NUM_THREADS=1 MUJOCO_GL=${MUJOCO_GL:-egl}
mkdir -p "$OUT"
E="--config configs/eval/libero.yaml --policy expert --libero.suite libero_spatial --libero.tasks [0,4]"
E="$E --libero.episodes 10 --video false --progress false"
for layout in "1 1" "4 1" "4 2"; do
  set -- $layout
  dir=$OUT/batch$1_workers$2
  [ -f "$dir/results.json" ] || $PY eval policy $E --batch_size "$1" --num_workers "$2" --out_dir "$dir" > "$dir.log" 2>&1
done
.venv/bin/python scripts/experiments/libero_batch_layout_table.py "$OUT"/batch*_workers*/ \
  --out docs/benchmarks/libero_batch_layout.json
