# Execution ablation at CPU scale: the in-distribution AMPLIFY and BC policies
# (configs/experiments/in_distribution_cpu.yaml, run first) executing the first 8 actions of each
# chunk open-loop instead of ACT temporal ensembling, on the same 99 rollouts (11 tasks x 3
# cameras x the first 3 AVDC seeds). Results: runs/experiments/ablations_cpu/<policy>_chunk8/.
set -e
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-2}
results=runs/experiments/in_distribution_cpu/results.json
for name in amplify bc; do
  bundle=$(.venv/bin/python -c "import json,sys; print(next(r['bundle'] for r in json.load(open('$results'))['runs'] if r['name'] == '$name'))")
  /usr/bin/time -v .venv/bin/amplify-wm eval policy --config configs/eval/avdc.yaml --seeds 3 --policy "$bundle" \
    --execution.mode chunk --execution.k 8 --progress false --out_dir runs/experiments/ablations_cpu/${name}_chunk8 \
    > runs/experiments/ablations_cpu_${name}_chunk8.log 2>&1
done
