# In-distribution at the scale of a 2-core CPU (the RESULTS run of issue 10): the same models and
# data as in_distribution.yaml, shorter training (AMPLIFY 1500 steps on the tokenizer's codes +
# 500 on the forward model's plans; BC the same 2000 steps) and AVDC's 11 tasks x 3 cameras with 3
# seeds each (99 rollouts per policy; the full protocol's 825 take about an hour per policy here).
# The seeds are the first 3 of AVDC's 25, the same for every run and the expert.
#   amplify-wm experiment policy --config configs/experiments/in_distribution_cpu.yaml
name: in_distribution_cpu
description: "In-distribution at CPU scale: AMPLIFY vs behaviour cloning on every demo of the 11 AVDC tasks (11 tasks x 3 cameras x 3 seeds)."
tokenizer: runs/tokenizer/experiments
forwards:
  - {name: all_videos, path: runs/forward/experiments}
runs:
  - {name: amplify, method: AMPLIFY, x: all demos, forward: all_videos, inverse: configs/inverse/experiments.yaml,
     overrides: {train.steps: 1500, finetune_steps: 500, train.progress: false}}
  - {name: bc, method: BC, x: all demos, inverse: configs/inverse/experiments_bc.yaml,
     overrides: {train.steps: 2000, train.progress: false}}
eval: configs/eval/avdc.yaml
eval_overrides: {seeds: 3, progress: false}
x_label: demos per task
out_dir: runs/experiments/in_distribution_cpu
