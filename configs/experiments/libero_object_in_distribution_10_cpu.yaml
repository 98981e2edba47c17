# LIBERO-Object in-distribution on the paper's evaluation protocol (issue 19, item 6): the runs of
# libero_object_in_distribution_cpu.yaml (the same trained stages, shared through stages_dir), but
# from the first 10 init states of every task, the paper's 10 rollouts per task (100 per policy).
# Paper's: 500 control steps, init states 0-9, success = the task's predicate; LIBERO's: 5 settling
# steps; ours: the generated demos (init states >= 10, never an evaluation start), both views.
# On two cores the three rows take hours: split them over two processes into one out_dir (each
# task's result is kept as it lands, so a stopped run resumes at its next task):
#   amplify-wm experiment policy --config configs/experiments/libero_object_in_distribution_10_cpu.yaml --only '["bc", "expert"]'
#   amplify-wm experiment policy --config configs/experiments/libero_object_in_distribution_10_cpu.yaml --only '["amplify"]'
name: libero_object_in_distribution_10_cpu
description: "LIBERO-Object in-distribution, the paper's protocol: 10 tasks x init states 0-9, both views; AMPLIFY vs BC vs the scripted expert."
tokenizer: runs/tokenizer/libero_object
forwards:
  - {name: libero_object, path: runs/forward/libero_object}
runs:
  - {name: amplify, method: AMPLIFY, x: all 10 tasks, forward: libero_object, inverse: configs/inverse/libero_object.yaml,
     overrides: {train.progress: false}}
  - {name: bc, method: BC, x: all 10 tasks, inverse: configs/inverse/libero_object_bc.yaml,
     overrides: {train.progress: false}}
eval: configs/eval/libero.yaml
eval_overrides: {libero: {suite: libero_object, episodes: 10}, num_workers: 1, progress: false}
x_label: split
stages_dir: runs/experiments/stages_libero
out_dir: runs/experiments/libero_object_in_distribution_10_cpu
