# Zero-shot over the number of training tasks, on the many-task dataset (49 tasks with demos;
# configs/data/metaworld_all.yaml): the forward model on the videos of all 49, the inverse models on
# the actions of the first 5 / 10 / 20 / all 39 training tasks, all evaluated on the same 10 held-out
# tasks (90 rollouts per policy), each with a training task on the same object whose motion is its
# reverse or a variant. Training tasks in a fixed random order (numpy default_rng(0).permutation of
# their sorted names, bin-picking removed): nested subsets, not hand-picked; zero_shot_cpu.yaml's
# training at every point, so a larger subset is more tasks, not more updates.
#   amplify-wm experiment policy --config configs/experiments/zero_shot_many_cpu.yaml
base: zero_shot_cpu.yaml
name: zero_shot_many_cpu
description: "Zero-shot over the number of training tasks: forward model on the videos of 49 v3 tasks; inverse models on the actions of 5 / 10 / 20 / 39 tasks; evaluated on 10 held-out tasks (3 cameras x 3 seeds)."
data: {data: data/metaworld_all, tracks: data/tracks/sim_all}
split:
  train_tasks: [door-lock, plate-slide-back-side, button-press, pick-place, pick-out-of-hole, box-close,
                soccer, handle-press, basketball, disassemble, peg-insert-side, handle-pull-side, plate-slide,
                plate-slide-side, push-wall, sweep, sweep-into, hand-insert, assembly, lever-pull, stick-pull, dial-turn,
                button-press-wall, reach-wall, pick-place-wall, handle-press-side, stick-push, coffee-push, hammer,
                door-unlock, door-open, coffee-button, window-open, button-press-topdown-wall, drawer-close, push,
                shelf-place, faucet-close, reach]
  held_out_tasks: [door-close, faucet-open, button-press-topdown, drawer-open, window-close, handle-pull,
                   plate-slide-back, coffee-pull, push-back, peg-unplug-side]
forwards:
  - {name: all_tasks, config: configs/forward/experiments.yaml, overrides: {train.steps: 3000, train.progress: false}}
runs:
  - {name: amplify_5, method: AMPLIFY, x: "5", train_tasks: 5, forward: all_tasks, inverse: configs/inverse/experiments.yaml, overrides: {train.steps: 1500, finetune_steps: 500, train.progress: false}}
  - {name: bc_5, method: BC, x: "5", train_tasks: 5, inverse: configs/inverse/experiments_bc.yaml, overrides: {train.steps: 2000, train.progress: false}}
  - {name: amplify_10, method: AMPLIFY, x: "10", train_tasks: 10, forward: all_tasks, inverse: configs/inverse/experiments.yaml, overrides: {train.steps: 1500, finetune_steps: 500, train.progress: false}}
  - {name: bc_10, method: BC, x: "10", train_tasks: 10, inverse: configs/inverse/experiments_bc.yaml, overrides: {train.steps: 2000, train.progress: false}}
  - {name: amplify_20, method: AMPLIFY, x: "20", train_tasks: 20, forward: all_tasks, inverse: configs/inverse/experiments.yaml, overrides: {train.steps: 1500, finetune_steps: 500, train.progress: false}}
  - {name: bc_20, method: BC, x: "20", train_tasks: 20, inverse: configs/inverse/experiments_bc.yaml, overrides: {train.steps: 2000, train.progress: false}}
  - {name: amplify_39, method: AMPLIFY, x: "39", forward: all_tasks, inverse: configs/inverse/experiments.yaml, overrides: {train.steps: 1500, finetune_steps: 500, train.progress: false}}
  - {name: bc_39, method: BC, x: "39", inverse: configs/inverse/experiments_bc.yaml, overrides: {train.steps: 2000, train.progress: false}}
eval_overrides: {seeds: 3}
x_label: inverse-training tasks
stages_dir: runs/experiments/stages_many
out_dir: runs/experiments/zero_shot_many_cpu
