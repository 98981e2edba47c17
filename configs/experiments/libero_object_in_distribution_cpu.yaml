# LIBERO-Object in-distribution at the scale of a 2-core CPU, on the generated dataset (10 tasks x
# 10 scripted-expert demos, 8 for training; configs/common/libero_object.yaml), both views: AMPLIFY
# (inverse 1200 steps on true codes + 400 on plans) against BC (1600 steps) and the scripted expert,
# on the paper's LIBERO protocol (configs/eval/libero.yaml) from init states 0-1 (20 rollouts per
# policy). Our demos start from init states >= 10, so no evaluation start was seen in training.
#   amplify-wm experiment policy --config configs/experiments/libero_object_in_distribution_cpu.yaml
name: libero_object_in_distribution_cpu
description: "LIBERO-Object in-distribution at CPU scale: 10 tasks x init states 0-1, both views; AMPLIFY vs BC vs the scripted expert."
tokenizer: runs/tokenizer/libero_object
forwards:
  - {name: libero_object, path: runs/forward/libero_object}
runs:
  - {name: amplify, method: AMPLIFY, x: all 10 tasks, forward: libero_object, inverse: configs/inverse/libero_object.yaml, overrides: {train.progress: false}}
  - {name: bc, method: BC, x: all 10 tasks, inverse: configs/inverse/libero_object_bc.yaml, overrides: {train.progress: false}}
eval: configs/eval/libero.yaml
eval_overrides: {libero: {suite: libero_object, episodes: 2}, num_workers: 1, progress: false}
x_label: split
stages_dir: runs/experiments/stages_libero
out_dir: runs/experiments/libero_object_in_distribution_cpu
