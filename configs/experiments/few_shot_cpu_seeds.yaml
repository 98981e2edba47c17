# few_shot_cpu.yaml's k = 2 over training seeds 0, 1 and 2 (0 and 1 are few_shot_cpu.yaml's runs,
# the same stages); the table adds each method's mean and spread. k = 5: few_shot_k5_cpu_seeds.yaml.
#   amplify-wm experiment policy --config configs/experiments/few_shot_cpu_seeds.yaml
base: few_shot_cpu.yaml
name: few_shot_cpu_seeds
description: "Few-shot k = 2 at CPU scale over 3 training seeds: the inverse model on 2 demos per task (AMPLIFY, BC); the forward model on all videos (11 tasks x 3 cameras x 3 seeds per run)."
runs:
  - {name: amplify_k2_s0, method: AMPLIFY, x: "2", forward: all_videos, inverse: configs/inverse/experiments.yaml, overrides: {data.episodes_per_task: 2, train.steps: 1000, finetune_steps: 300, train.progress: false, train.seed: 0}}
  - {name: bc_k2_s0, method: BC, x: "2", inverse: configs/inverse/experiments_bc.yaml, overrides: {data.episodes_per_task: 2, train.steps: 1300, train.progress: false, train.seed: 0}}
  - {name: amplify_k2_s1, method: AMPLIFY, x: "2", forward: all_videos, inverse: configs/inverse/experiments.yaml, overrides: {data.episodes_per_task: 2, train.steps: 1000, finetune_steps: 300, train.progress: false, train.seed: 1}}
  - {name: bc_k2_s1, method: BC, x: "2", inverse: configs/inverse/experiments_bc.yaml, overrides: {data.episodes_per_task: 2, train.steps: 1300, train.progress: false, train.seed: 1}}
  - {name: amplify_k2_s2, method: AMPLIFY, x: "2", forward: all_videos, inverse: configs/inverse/experiments.yaml, overrides: {data.episodes_per_task: 2, train.steps: 1000, finetune_steps: 300, train.progress: false, train.seed: 2}}
  - {name: bc_k2_s2, method: BC, x: "2", inverse: configs/inverse/experiments_bc.yaml, overrides: {data.episodes_per_task: 2, train.steps: 1300, train.progress: false, train.seed: 2}}
out_dir: runs/experiments/few_shot_cpu_seeds
