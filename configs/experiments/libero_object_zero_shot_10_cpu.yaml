# libero_object_zero_shot_cpu.yaml's runs (the same stages) on the paper's protocol: the 3 held-out
# tasks from init states 0-9 (30 rollouts per policy); rows can run as two processes, as the
# in-distribution one's (`--only '["bc", "expert"]'` beside `--only '["amplify"]'`).
#   amplify-wm experiment policy --config configs/experiments/libero_object_zero_shot_10_cpu.yaml
base: libero_object_zero_shot_cpu.yaml
name: libero_object_zero_shot_10_cpu
description: "LIBERO-Object zero-shot, the paper's protocol: forward model on the videos of all 10 tasks; inverse models on the actions of 7; evaluated on the 3 held-out tasks x init states 0-9."
eval_overrides: {libero: {episodes: 10}}
out_dir: runs/experiments/libero_object_zero_shot_10_cpu
