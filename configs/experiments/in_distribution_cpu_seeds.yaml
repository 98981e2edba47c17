# in_distribution_cpu.yaml over training seeds 0, 1 and 2 (seed 0 is that preset's run, the same
# stage); the table adds each method's mean and spread.
#   amplify-wm experiment policy --config configs/experiments/in_distribution_cpu_seeds.yaml
base: in_distribution_cpu.yaml
name: in_distribution_cpu_seeds
description: "In-distribution at CPU scale over 3 training seeds: AMPLIFY vs behaviour cloning on every demo of the 11 AVDC tasks (11 tasks x 3 cameras x 3 seeds per run)."
runs:
  - {name: amplify_s0, method: AMPLIFY, x: all demos, forward: all_videos, inverse: configs/inverse/experiments.yaml, overrides: {train.steps: 1500, finetune_steps: 500, train.progress: false, train.seed: 0}}
  - {name: bc_s0, method: BC, x: all demos, inverse: configs/inverse/experiments_bc.yaml, overrides: {train.steps: 2000, train.progress: false, train.seed: 0}}
  - {name: amplify_s1, method: AMPLIFY, x: all demos, forward: all_videos, inverse: configs/inverse/experiments.yaml, overrides: {train.steps: 1500, finetune_steps: 500, train.progress: false, train.seed: 1}}
  - {name: bc_s1, method: BC, x: all demos, inverse: configs/inverse/experiments_bc.yaml, overrides: {train.steps: 2000, train.progress: false, train.seed: 1}}
  - {name: amplify_s2, method: AMPLIFY, x: all demos, forward: all_videos, inverse: configs/inverse/experiments.yaml, overrides: {train.steps: 1500, finetune_steps: 500, train.progress: false, train.seed: 2}}
  - {name: bc_s2, method: BC, x: all demos, inverse: configs/inverse/experiments_bc.yaml, overrides: {train.steps: 2000, train.progress: false, train.seed: 2}}
out_dir: runs/experiments/in_distribution_cpu_seeds
