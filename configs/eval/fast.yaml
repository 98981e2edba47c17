# CI-sized closed-loop check: 2 tasks x 1 camera x 4 seeds (base 9, as avdc.yaml), at most 200
# simulator steps, with videos.   amplify-wm eval policy --config configs/eval/fast.yaml --policy expert
tasks: [button-press, door-open]
seeds: 4
max_env_steps: 200
out_dir: runs/eval_policy/fast
