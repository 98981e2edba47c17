# AVDC's Meta-World protocol (Ko et al. 2023; DESIGN.md §2): 11 tasks x cameras corner, corner2,
# corner3 x 25 seeds = 825 rollouts, at most 500 simulator steps (125 policy steps at 20 Hz).
# Seeds 9 * 100000 + task_index * 1000 + k: disjoint from the experiments dataset (seed base 1).
#   amplify-wm eval policy --config configs/eval/avdc.yaml --policy runs/policy/amplify
#   amplify-wm eval policy --config configs/eval/avdc.yaml --policy expert --out_dir runs/eval_policy/avdc_expert
tasks: [door-open, door-close, basketball, shelf-place, button-press, button-press-topdown, faucet-close,
        faucet-open, handle-press, hammer, assembly]
cameras: [corner, corner2, corner3]
seeds: 25
seed_base: 9
max_env_steps: 500
frame_stride: 4
training_data: [data/metaworld_experiments]
num_workers: 2
out_dir: runs/eval_policy/avdc
