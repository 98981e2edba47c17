# Video scaling at CPU scale (configs/experiments/video_scaling_cpu.yaml): three new
# forward models (2 / 5 / 10 videos per task), three AMPLIFY inverse models, five evaluations.
# Resumable: run it again after an interruption and finished stages are skipped.
set -e
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-2}
/usr/bin/time -v .venv/bin/amplify-wm experiment policy --config configs/experiments/video_scaling_cpu.yaml \
  > runs/experiments_video_scaling_cpu.log 2>&1
