# libero_object_zero_shot_10_cpu.yaml over training seeds 0 and 1 for AMPLIFY's inverse model and
# for BC (seed 0 is that preset's run, the same stage in the same stages_dir, reused where it was
# trained). The table adds each method's mean and standard deviation over its runs, and their
# difference against that spread. Its rows can run as separate processes into one out_dir
# (`--only '["amplify_s1"]'` beside `--only '["bc_s1"]'`).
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
