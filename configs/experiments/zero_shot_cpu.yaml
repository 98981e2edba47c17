# Zero-shot at the scale of a 2-core CPU (the RESULTS run of issue 10): zero_shot.yaml's split
# and models with in_distribution_cpu.yaml's training (AMPLIFY 1500 steps on the tokenizer's
# codes of the true tracks + 500 on the forward model's plans; BC the same 2000 steps), evaluated
# on the 3 held-out tasks x AVDC's 3 cameras x the first 5 of its 25 seeds (45 rollouts per policy).
# The forward model (runs/forward/experiments) saw the videos of all 11 tasks; the inverse models
# the actions of the 8 training tasks only.
#   amplify-wm experiment policy --config configs/experiments/zero_shot_cpu.yaml
name: zero_shot_cpu
description: "Zero-shot at CPU scale: forward model on the videos of all tasks; inverse model on the actions of 8 tasks; evaluated on the 3 held-out tasks (3 cameras x 5 seeds)."
tokenizer: runs/tokenizer/experiments
split:
  train_tasks: [door-open, basketball, shelf-place, button-press, faucet-close, handle-press, hammer, assembly]
  held_out_tasks: [door-close, faucet-open, button-press-topdown]
forwards:
  - {name: all_videos, path: runs/forward/experiments}
runs:
  - {name: amplify, method: AMPLIFY, x: held-out tasks, forward: all_videos, inverse: configs/inverse/experiments.yaml,
     overrides: {train.steps: 1500, finetune_steps: 500, train.progress: false}}
  - {name: bc, method: BC, x: held-out tasks, inverse: configs/inverse/experiments_bc.yaml,
     overrides: {train.steps: 2000, train.progress: false}}
eval: configs/eval/avdc.yaml
eval_overrides: {seeds: 5, progress: false}
x_label: split
out_dir: runs/experiments/zero_shot_cpu
