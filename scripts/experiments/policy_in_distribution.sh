# In-distribution at CPU scale (configs/experiments/in_distribution_cpu.yaml).
set -e
cd "$(dirname "$0")/../.."
/usr/bin/time -v .venv/bin/amplify-wm experiment policy --config configs/experiments/in_distribution_cpu.yaml \
  > runs/experiments_in_distribution_cpu.log 2>&1
