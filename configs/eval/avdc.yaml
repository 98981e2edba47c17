# AVDC's Meta-World protocol (Ko et al. 2023): its 11 tasks (the defaults) x cameras corner,
# corner2, corner3 x 25 seeds = 825 rollouts, at most 500 simulator steps (125 policy steps at
# 20 Hz). Seeds 9 * 100000 + task_index * 1000 + k: disjoint from the experiments dataset (seed base 1).
#   amplify-wm eval policy --config configs/eval/avdc.yaml --policy runs/policy/amplify
#   amplify-wm eval policy --config configs/eval/avdc.yaml --policy expert --out_dir runs/eval_policy/avdc_expert
cameras: [corner, corner2, corner3]
training_data: [data/metaworld_experiments]
out_dir: runs/eval_policy/avdc
