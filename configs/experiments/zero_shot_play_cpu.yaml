# Does the inverse model need task-specific actions? zero_shot_many_cpu.yaml with inverse models
# on the play data of its 39 training tasks (configs/data/metaworld_play.yaml; a second seed, _s1)
# beside its runs on their demos (amplify_39, bc_39: the same stages). The paper's claim predicts
# AMPLIFY on play data near AMPLIFY on demos, both above BC.
#   amplify-wm experiment policy --config configs/experiments/zero_shot_play_cpu.yaml
base: zero_shot_many_cpu.yaml
name: zero_shot_play_cpu
description: "Zero-shot with play data: inverse models on perturbed-expert rollouts of 39 tasks (or their demos); forward model on the videos of 49 tasks; evaluated on 10 held-out tasks (3 cameras x 3 seeds)."
runs:
  - {name: amplify_play, method: AMPLIFY, x: play, forward: all_tasks, inverse: configs/inverse/experiments.yaml, overrides: {data.data: data/metaworld_play, data.tracks: data/tracks/sim_play, train.steps: 1500, finetune_steps: 500, train.progress: false}}
  - {name: bc_play, method: BC, x: play, inverse: configs/inverse/experiments_bc.yaml, overrides: {data.data: data/metaworld_play, data.tracks: data/tracks/sim_play, train.steps: 2000, train.progress: false}}
  - {name: amplify_play_s1, method: AMPLIFY, x: play, forward: all_tasks, inverse: configs/inverse/experiments.yaml, overrides: {data.data: data/metaworld_play, data.tracks: data/tracks/sim_play, train.steps: 1500, finetune_steps: 500, train.progress: false, train.seed: 1}}
  - {name: bc_play_s1, method: BC, x: play, inverse: configs/inverse/experiments_bc.yaml, overrides: {data.data: data/metaworld_play, data.tracks: data/tracks/sim_play, train.steps: 2000, train.progress: false, train.seed: 1}}
  - {name: amplify_39, method: AMPLIFY, x: demos, forward: all_tasks, inverse: configs/inverse/experiments.yaml, overrides: {train.steps: 1500, finetune_steps: 500, train.progress: false}}
  - {name: bc_39, method: BC, x: demos, inverse: configs/inverse/experiments_bc.yaml, overrides: {train.steps: 2000, train.progress: false}}
x_label: inverse-training actions (39 tasks)
out_dir: runs/experiments/zero_shot_play_cpu
