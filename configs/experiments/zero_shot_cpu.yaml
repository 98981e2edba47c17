# Zero-shot at the scale of a 2-core CPU: zero_shot.yaml with in_distribution_cpu.yaml's training,
# on the 3 held-out tasks x 3 cameras x the first 5 of AVDC's 25 seeds (45 rollouts per policy).
#   amplify-wm experiment policy --config configs/experiments/zero_shot_cpu.yaml
base: zero_shot.yaml
name: zero_shot_cpu
description: "Zero-shot at CPU scale: forward model on the videos of all tasks; inverse model on the actions of 8 tasks; evaluated on the 3 held-out tasks (3 cameras x 5 seeds)."
runs:
  - {name: amplify, method: AMPLIFY, x: held-out tasks, forward: all_videos, inverse: configs/inverse/experiments.yaml, overrides: {train.steps: 1500, finetune_steps: 500, train.progress: false}}
  - {name: bc, method: BC, x: held-out tasks, inverse: configs/inverse/experiments_bc.yaml, overrides: {train.steps: 2000, train.progress: false}}
eval_overrides: {seeds: 5, progress: false}
out_dir: runs/experiments/zero_shot_cpu
