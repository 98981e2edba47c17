# Sourced by zero_shot_many_chain.sh and zero_shot_many_late_points.sh (not run on its own): the
# repository root as the working folder, one thread per process, the CLI, the experiment preset,
# the logs folder and `step MESSAGE` (the message, timed).
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
export MUJOCO_GL=egl OMP_NUM_THREADS=1
amp=.venv/bin/amplify-wm
exp=configs/experiments/zero_shot_many_cpu.yaml
logs=runs/logs
mkdir -p "$logs"
step() { echo "$(date +%H:%M:%S) $1"; }
