# In-distribution at the scale of a 2-core CPU: in_distribution_cpu_825.yaml's runs (the same
# stages) evaluated on AVDC's 11 tasks x 3 cameras with the first 3 of its 25 seeds, the same for
# every run and the expert (99 rollouts per policy).
#   amplify-wm experiment policy --config configs/experiments/in_distribution_cpu.yaml
base: in_distribution_cpu_825.yaml
name: in_distribution_cpu
description: "In-distribution at CPU scale: AMPLIFY vs behaviour cloning on every demo of the 11 AVDC tasks (11 tasks x 3 cameras x 3 seeds)."
eval_overrides: {seeds: 3}
out_dir: runs/experiments/in_distribution_cpu
