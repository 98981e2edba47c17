# Video scaling: the forward model on the first 0 / 2 / 5 / 10 / all (20) training videos of each
# task (nested; 2 = the inverse model's own demos), the inverse model on 2 demos per task in every
# row. "0 videos" is behaviour cloning: without video there is no forward model to plan with.
# The motion tokenizer is the same in every row, trained on the tracks of all videos.
#   amplify-wm experiment policy --config configs/experiments/video_scaling.yaml
base: in_distribution.yaml
name: video_scaling
description: "Video scaling: forward model on 0 / 2 / 5 / 10 / all videos per task, inverse model on 2 demos per task (0 videos = BC)."
forwards:
  - {name: videos_2, config: configs/forward/experiments.yaml, overrides: {data.episodes_per_task: 2}}
  - {name: videos_5, config: configs/forward/experiments.yaml, overrides: {data.episodes_per_task: 5}}
  - {name: videos_10, config: configs/forward/experiments.yaml, overrides: {data.episodes_per_task: 10}}
  - {name: videos_all, path: runs/forward/experiments}
inverse_overrides: {data.episodes_per_task: 2}
runs:
  - {name: bc_videos_0, method: BC (no video), x: "0", inverse: configs/inverse/experiments_bc.yaml}
  - {name: amplify_videos_2, method: AMPLIFY, x: "2", forward: videos_2, inverse: configs/inverse/experiments.yaml}
  - {name: amplify_videos_5, method: AMPLIFY, x: "5", forward: videos_5, inverse: configs/inverse/experiments.yaml}
  - {name: amplify_videos_10, method: AMPLIFY, x: "10", forward: videos_10, inverse: configs/inverse/experiments.yaml}
  - {name: amplify_videos_all, method: AMPLIFY, x: all, forward: videos_all, inverse: configs/inverse/experiments.yaml}
x_label: videos per task (forward model)
out_dir: runs/experiments/video_scaling
