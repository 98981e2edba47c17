# In-distribution at the scale of a 2-core CPU: in_distribution_cpu_825.yaml's runs (the same
# stages) on the first 3 of AVDC's 25 seeds (99 rollouts per policy).
#   amplify-wm experiment policy --config configs/experiments/in_distribution_cpu.yaml
base: in_distribution.yaml
name: in_distribution_cpu
description: "In-distribution at CPU scale: AMPLIFY vs behaviour cloning on every demo of the 11 AVDC tasks (11 tasks x 3 cameras x 3 seeds)."
runs:
  - {name: amplify, method: AMPLIFY, x: all demos, forward: all_videos, inverse: configs/inverse/experiments.yaml, overrides: {train.steps: 1500, finetune_steps: 500, train.progress: false}}
  - {name: bc, method: BC, x: all demos, inverse: configs/inverse/experiments_bc.yaml, overrides: {train.steps: 2000, train.progress: false}}
eval_overrides: {seeds: 3, progress: false}
out_dir: runs/experiments/in_distribution_cpu
