# Few-shot (paper "Few-shot" table; target: AMPLIFY >= 1.5x BC at 2 and 5 demos): the inverse
# model (AMPLIFY, BC) on the first k in {2, 5, 10} training demos of each task (nested subsets;
# data.episodes_per_task), the forward model on all videos; AVDC's protocol.
#   amplify-wm experiment policy --config configs/experiments/few_shot.yaml
base: in_distribution.yaml
name: few_shot
description: "Few-shot: the inverse model on k demos per task (AMPLIFY, BC); the forward model on all videos."
runs:
  - {name: amplify_k2, method: AMPLIFY, x: "2", forward: all_videos, inverse: configs/inverse/experiments.yaml, overrides: {data.episodes_per_task: 2}}
  - {name: bc_k2, method: BC, x: "2", inverse: configs/inverse/experiments_bc.yaml, overrides: {data.episodes_per_task: 2}}
  - {name: amplify_k5, method: AMPLIFY, x: "5", forward: all_videos, inverse: configs/inverse/experiments.yaml, overrides: {data.episodes_per_task: 5}}
  - {name: bc_k5, method: BC, x: "5", inverse: configs/inverse/experiments_bc.yaml, overrides: {data.episodes_per_task: 5}}
  - {name: amplify_k10, method: AMPLIFY, x: "10", forward: all_videos, inverse: configs/inverse/experiments.yaml, overrides: {data.episodes_per_task: 10}}
  - {name: bc_k10, method: BC, x: "10", inverse: configs/inverse/experiments_bc.yaml, overrides: {data.episodes_per_task: 10}}
x_label: demos per task (actions)
out_dir: runs/experiments/few_shot
