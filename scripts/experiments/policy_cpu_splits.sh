# Zero-shot and few-shot at CPU scale (configs/experiments/{zero_shot,few_shot}_cpu.yaml),
# one after the other, one thread per process (other jobs share the two cores).
set -e
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
for name in zero_shot_cpu few_shot_cpu; do
  /usr/bin/time -v .venv/bin/amplify-wm experiment policy --config configs/experiments/$name.yaml \
    > runs/experiments_$name.log 2>&1
done
