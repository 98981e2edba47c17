# CI-sized closed-loop check: 2 tasks x 1 camera x 4 seeds, at most 200 simulator steps (50 policy
# steps), with videos. Same seeds scheme as avdc.yaml (base 9), so its seeds never train.
#   amplify-wm eval policy --config configs/eval/fast.yaml --policy expert
tasks: [button-press, door-open]
seeds: 4
max_env_steps: 200
out_dir: runs/eval_policy/fast
