# AVDC's Meta-World protocol (Ko et al. 2023): its 11 tasks (the defaults) x 3 cameras x 25 seeds
# (9 * 100000 + task_index * 1000 + k, never a training seed) = 825 rollouts of at most 500 steps.
#   amplify-wm eval policy --config configs/eval/avdc.yaml --policy runs/policy/amplify
cameras: [corner, corner2, corner3]
training_data: [data/metaworld_experiments]
out_dir: runs/eval_policy/avdc
