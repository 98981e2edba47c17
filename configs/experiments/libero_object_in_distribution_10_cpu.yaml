# libero_object_in_distribution_cpu.yaml's runs (the same stages) on the paper's protocol: init
# states 0-9 of every task (100 rollouts per policy). Hours on two cores: split the rows over two
# processes into one out_dir (each task's result is kept as it lands, so a stopped run resumes):
#   amplify-wm experiment policy --config configs/experiments/libero_object_in_distribution_10_cpu.yaml --only '["bc", "expert"]'
#   amplify-wm experiment policy --config configs/experiments/libero_object_in_distribution_10_cpu.yaml --only '["amplify"]'
base: libero_object_in_distribution_cpu.yaml
name: libero_object_in_distribution_10_cpu
description: "LIBERO-Object in-distribution, the paper's protocol: 10 tasks x init states 0-9, both views; AMPLIFY vs BC vs the scripted expert."
eval_overrides: {libero: {episodes: 10}}
out_dir: runs/experiments/libero_object_in_distribution_10_cpu
