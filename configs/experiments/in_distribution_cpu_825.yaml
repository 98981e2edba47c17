# In-distribution at the scale of a 2-core CPU under AVDC's full protocol (825 rollouts per
# policy, about an hour of one thread each): in_distribution.yaml with shorter training (AMPLIFY
# 1500 steps on the tokenizer's codes + 500 on the forward model's plans; BC the same 2000 steps).
# AVDC's 43.1 % is an action-free policy on Meta-World v2; these learn from 20 demos per task, in v3.
#   amplify-wm experiment policy --config configs/experiments/in_distribution_cpu_825.yaml
base: in_distribution.yaml
name: in_distribution_cpu_825
description: "In-distribution at CPU scale, AVDC's full protocol: 11 tasks x 3 cameras x 25 seeds = 825 rollouts per policy."
runs:
  - {name: amplify, method: AMPLIFY, x: all demos, forward: all_videos, inverse: configs/inverse/experiments.yaml, overrides: {train.steps: 1500, finetune_steps: 500, train.progress: false}}
  - {name: bc, method: BC, x: all demos, inverse: configs/inverse/experiments_bc.yaml, overrides: {train.steps: 2000, train.progress: false}}
eval_overrides: {progress: false}
out_dir: runs/experiments/in_distribution_cpu_825
