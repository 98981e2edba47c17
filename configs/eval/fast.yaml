# CI-sized closed-loop check: 2 tasks x 1 camera x 4 seeds, at most 200 simulator steps (50 policy
# steps), no video. Same seeds scheme as avdc.yaml (base 9), so its seeds never train.
#   amplify-wm eval policy --config configs/eval/fast.yaml --policy expert
tasks: [button-press, door-open]
cameras: [corner]
seeds: 4
seed_base: 9
max_env_steps: 200
frame_stride: 4
num_workers: 2
video: true
video_episodes: 4
out_dir: runs/eval_policy/fast
