# Zero-shot task generalisation (paper "Zero-shot" table; target: AMPLIFY >= 30% where BC ~ 0):
# the forward model on the videos of all 11 tasks, the inverse model on the actions of 8, evaluated
# on the other 3. Each held-out task has a training task on the same object whose motion is its
# reverse or mirror (door-close / door-open, faucet-open / faucet-close, button-press-topdown /
# button-press): the inverse model has seen actions that produce such motions, never these tasks;
# what to do in them is only in the videos the forward model saw.
#   amplify-wm experiment policy --config configs/experiments/zero_shot.yaml
base: in_distribution.yaml
name: zero_shot
description: "Zero-shot: forward model on the videos of all tasks; inverse model on the actions of 8 tasks; evaluated on the 3 held-out tasks."
split:
  train_tasks: [door-open, basketball, shelf-place, button-press, faucet-close, handle-press, hammer, assembly]
  held_out_tasks: [door-close, faucet-open, button-press-topdown]
runs:
  - {name: amplify, method: AMPLIFY, x: held-out tasks, forward: all_videos, inverse: configs/inverse/experiments.yaml}
  - {name: bc, method: BC, x: held-out tasks, inverse: configs/inverse/experiments_bc.yaml}
x_label: split
out_dir: runs/experiments/zero_shot
