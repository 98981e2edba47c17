# few_shot_cpu_seeds.yaml with 5 demos per task (seed 0 is few_shot_cpu.yaml's k = 5 run, the same stage).
#   amplify-wm experiment policy --config configs/experiments/few_shot_k5_cpu_seeds.yaml
base: few_shot_cpu_seeds.yaml
name: few_shot_k5_cpu_seeds
description: "Few-shot k = 5 at CPU scale over 3 training seeds: the inverse model on 5 demos per task (AMPLIFY, BC); the forward model on all videos (11 tasks x 3 cameras x 3 seeds per run)."
runs:
  - {name: amplify_k5_s0, method: AMPLIFY, x: "5", forward: all_videos, inverse: configs/inverse/experiments.yaml, overrides: {data.episodes_per_task: 5, train.steps: 1000, finetune_steps: 300, train.progress: false, train.seed: 0}}
  - {name: bc_k5_s0, method: BC, x: "5", inverse: configs/inverse/experiments_bc.yaml, overrides: {data.episodes_per_task: 5, train.steps: 1300, train.progress: false, train.seed: 0}}
  - {name: amplify_k5_s1, method: AMPLIFY, x: "5", forward: all_videos, inverse: configs/inverse/experiments.yaml, overrides: {data.episodes_per_task: 5, train.steps: 1000, finetune_steps: 300, train.progress: false, train.seed: 1}}
  - {name: bc_k5_s1, method: BC, x: "5", inverse: configs/inverse/experiments_bc.yaml, overrides: {data.episodes_per_task: 5, train.steps: 1300, train.progress: false, train.seed: 1}}
  - {name: amplify_k5_s2, method: AMPLIFY, x: "5", forward: all_videos, inverse: configs/inverse/experiments.yaml, overrides: {data.episodes_per_task: 5, train.steps: 1000, finetune_steps: 300, train.progress: false, train.seed: 2}}
  - {name: bc_k5_s2, method: BC, x: "5", inverse: configs/inverse/experiments_bc.yaml, overrides: {data.episodes_per_task: 5, train.steps: 1300, train.progress: false, train.seed: 2}}
out_dir: runs/experiments/few_shot_k5_cpu_seeds
