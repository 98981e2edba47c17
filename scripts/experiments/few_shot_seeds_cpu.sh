# Few-shot at CPU scale with the k = 2 rows trained again from seed 1
# (configs/experiments/few_shot_cpu.yaml): the earlier rows and the expert are reused as recorded.
set -e
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-2}
/usr/bin/time -v .venv/bin/amplify-wm experiment policy --config configs/experiments/few_shot_cpu.yaml \
  > runs/experiments_few_shot_cpu_seeds.log 2>&1
