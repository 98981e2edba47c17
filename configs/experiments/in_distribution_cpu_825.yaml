# In-distribution at CPU scale under AVDC's full protocol (issue 20, item 4): in_distribution_cpu.yaml's
# AMPLIFY and BC (training seed 0, the same stages) and the scripted expert, evaluated on AVDC's 11
# tasks x 3 cameras x all 25 of its seeds = 825 rollouts per policy (configs/eval/avdc.yaml as it is).
# AVDC's 43.1 % over the same protocol is an action-free policy on Meta-World v2; these are trained
# on 20 action-labelled demos per task, in v3. About an hour of one thread per policy here.
#   amplify-wm experiment policy --config configs/experiments/in_distribution_cpu_825.yaml
name: in_distribution_cpu_825
description: "In-distribution at CPU scale, AVDC's full protocol: 11 tasks x 3 cameras x 25 seeds = 825 rollouts per policy."
tokenizer: runs/tokenizer/experiments
forwards:
  - {name: all_videos, path: runs/forward/experiments}
runs:
  - {name: amplify, method: AMPLIFY, x: all demos, forward: all_videos, inverse: configs/inverse/experiments.yaml,
     overrides: {train.steps: 1500, finetune_steps: 500, train.progress: false}}
  - {name: bc, method: BC, x: all demos, inverse: configs/inverse/experiments_bc.yaml,
     overrides: {train.steps: 2000, train.progress: false}}
eval: configs/eval/avdc.yaml
eval_overrides: {progress: false}
x_label: demos per task
out_dir: runs/experiments/in_distribution_cpu_825
