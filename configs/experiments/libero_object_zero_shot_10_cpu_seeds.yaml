# libero_object_zero_shot_10_cpu.yaml over training seeds 0 and 1 (seed 0 is that preset's run,
# the same stage); the table adds each method's mean and spread. Rows can run as separate processes.
#   amplify-wm experiment policy --config configs/experiments/libero_object_zero_shot_10_cpu_seeds.yaml
base: libero_object_zero_shot_10_cpu.yaml
name: libero_object_zero_shot_10_cpu_seeds
description: "LIBERO-Object zero-shot, the paper's protocol, over 2 training seeds: forward model on the videos of all 10 tasks; inverse models on the actions of 7; evaluated on the 3 held-out tasks x init states 0-9."
runs:
  - {name: amplify_s0, method: AMPLIFY, x: held-out tasks, forward: all_videos, inverse: configs/inverse/libero_object.yaml, overrides: {train.progress: false, train.seed: 0}}
  - {name: bc_s0, method: BC, x: held-out tasks, inverse: configs/inverse/libero_object_bc.yaml, overrides: {train.progress: false, train.seed: 0}}
  - {name: amplify_s1, method: AMPLIFY, x: held-out tasks, forward: all_videos, inverse: configs/inverse/libero_object.yaml, overrides: {train.progress: false, train.seed: 1}}
  - {name: bc_s1, method: BC, x: held-out tasks, inverse: configs/inverse/libero_object_bc.yaml, overrides: {train.progress: false, train.seed: 1}}
out_dir: runs/experiments/libero_object_zero_shot_10_cpu_seeds
