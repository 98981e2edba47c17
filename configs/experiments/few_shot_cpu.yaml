# Few-shot at the scale of a 2-core CPU: few_shot.yaml with shorter training (AMPLIFY 1000 steps on
# codes + 300 on plans; BC the same 1300), evaluated like in_distribution_cpu.yaml (99 rollouts per
# policy). k = 2 runs again with training seed 1: how much one run's luck moves a row.
#   amplify-wm experiment policy --config configs/experiments/few_shot_cpu.yaml
base: few_shot.yaml
name: few_shot_cpu
description: "Few-shot at CPU scale: the inverse model on k = 2, 5 or 10 demos per task (AMPLIFY, BC); the forward model on all videos (11 tasks x 3 cameras x 3 seeds)."
runs:
  - {name: amplify_k2, method: AMPLIFY, x: "2", forward: all_videos, inverse: configs/inverse/experiments.yaml, overrides: {data.episodes_per_task: 2, train.steps: 1000, finetune_steps: 300, train.progress: false}}
  - {name: bc_k2, method: BC, x: "2", inverse: configs/inverse/experiments_bc.yaml, overrides: {data.episodes_per_task: 2, train.steps: 1300, train.progress: false}}
  - {name: amplify_k2_seed1, method: AMPLIFY, x: "2", forward: all_videos, inverse: configs/inverse/experiments.yaml, overrides: {data.episodes_per_task: 2, train.steps: 1000, finetune_steps: 300, train.progress: false, train.seed: 1}}
  - {name: bc_k2_seed1, method: BC, x: "2", inverse: configs/inverse/experiments_bc.yaml, overrides: {data.episodes_per_task: 2, train.steps: 1300, train.progress: false, train.seed: 1}}
  - {name: amplify_k5, method: AMPLIFY, x: "5", forward: all_videos, inverse: configs/inverse/experiments.yaml, overrides: {data.episodes_per_task: 5, train.steps: 1000, finetune_steps: 300, train.progress: false}}
  - {name: bc_k5, method: BC, x: "5", inverse: configs/inverse/experiments_bc.yaml, overrides: {data.episodes_per_task: 5, train.steps: 1300, train.progress: false}}
  - {name: amplify_k10, method: AMPLIFY, x: "10", forward: all_videos, inverse: configs/inverse/experiments.yaml, overrides: {data.episodes_per_task: 10, train.steps: 1000, finetune_steps: 300, train.progress: false}}
  - {name: bc_k10, method: BC, x: "10", inverse: configs/inverse/experiments_bc.yaml, overrides: {data.episodes_per_task: 10, train.steps: 1300, train.progress: false}}
eval_overrides: {seeds: 3, progress: false}
out_dir: runs/experiments/few_shot_cpu
