# Video scaling at the scale of a 2-core CPU: video_scaling.yaml with few_shot_cpu.yaml's k = 2
# training and evaluation. Its rows "0" and "all" are few_shot_cpu.yaml's bc_k2 and amplify_k2
# (the same stages, shared by content key, on the same seeds): they must reproduce those numbers.
#   amplify-wm experiment policy --config configs/experiments/video_scaling_cpu.yaml
base: video_scaling.yaml
name: video_scaling_cpu
description: "Video scaling at CPU scale: forward model on 0 / 2 / 5 / 10 / all videos per task, inverse model on 2 demos per task (0 videos = BC; 11 tasks x 3 cameras x 3 seeds)."
forwards:
  - {name: videos_2, config: configs/forward/experiments.yaml, overrides: {data.episodes_per_task: 2, train.progress: false}}
  - {name: videos_5, config: configs/forward/experiments.yaml, overrides: {data.episodes_per_task: 5, train.progress: false}}
  - {name: videos_10, config: configs/forward/experiments.yaml, overrides: {data.episodes_per_task: 10, train.progress: false}}
  - {name: videos_all, path: runs/forward/experiments}
inverse_overrides: {train.progress: false}
runs:
  - {name: bc_videos_0, method: BC (no video), x: "0", inverse: configs/inverse/experiments_bc.yaml, overrides: {train.steps: 1300}}
  - {name: amplify_videos_2, method: AMPLIFY, x: "2", forward: videos_2, inverse: configs/inverse/experiments.yaml, overrides: {train.steps: 1000, finetune_steps: 300}}
  - {name: amplify_videos_5, method: AMPLIFY, x: "5", forward: videos_5, inverse: configs/inverse/experiments.yaml, overrides: {train.steps: 1000, finetune_steps: 300}}
  - {name: amplify_videos_10, method: AMPLIFY, x: "10", forward: videos_10, inverse: configs/inverse/experiments.yaml, overrides: {train.steps: 1000, finetune_steps: 300}}
  - {name: amplify_videos_all, method: AMPLIFY, x: all, forward: videos_all, inverse: configs/inverse/experiments.yaml, overrides: {train.steps: 1000, finetune_steps: 300}}
eval_overrides: {seeds: 3, progress: false}
out_dir: runs/experiments/video_scaling_cpu
