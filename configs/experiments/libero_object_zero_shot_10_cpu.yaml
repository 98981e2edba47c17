# libero_object_zero_shot_cpu.yaml's runs, split and stages on the paper's evaluation protocol: the
# 3 held-out tasks from the first 10 init states of each (30 rollouts per policy). As for the
# in-distribution 10-init-state preset, the rows can run as two processes into one out_dir:
#   amplify-wm experiment policy --config configs/experiments/libero_object_zero_shot_10_cpu.yaml --only '["bc", "expert"]'
#   amplify-wm experiment policy --config configs/experiments/libero_object_zero_shot_10_cpu.yaml --only '["amplify"]'
base: libero_object_zero_shot_cpu.yaml
name: libero_object_zero_shot_10_cpu
description: "LIBERO-Object zero-shot, the paper's protocol: forward model on the videos of all 10 tasks; inverse models on the actions of 7; evaluated on the 3 held-out tasks x init states 0-9."
eval_overrides: {libero: {episodes: 10}}
out_dir: runs/experiments/libero_object_zero_shot_10_cpu
