# Video scaling at the scale of a 2-core CPU (the RESULTS run of issue 10): video_scaling.yaml's
# rows - the forward model on 0 / 2 / 5 / 10 / all (20) videos per task, the inverse model on 2
# demos per task - with few_shot_cpu.yaml's k = 2 inverse training (AMPLIFY 1000 steps on the
# tokenizer's codes + 300 on the forward model's plans; BC the same 1300 steps) and its
# evaluation: AVDC's 11 tasks x 3 cameras x the first 3 of its 25 seeds (99 rollouts per policy).
# The forward models train with the experiments preset (1500 steps x 32) on the first k training
# episodes of each task; "all" is runs/forward/experiments. The rows "0" and "all" resolve to the
# same stages as few_shot_cpu.yaml's bc_k2 and amplify_k2 (trained stages are shared by content
# key) and are evaluated again here on the same seeds, so they must reproduce those numbers.
# "0 videos" is behaviour cloning (no forward model without video); the tokenizer is the same in
# every row, trained on the tracks of all videos (video_scaling.yaml states the same caveat).
#   amplify-wm experiment policy --config configs/experiments/video_scaling_cpu.yaml
name: video_scaling_cpu
description: "Video scaling at CPU scale: forward model on 0 / 2 / 5 / 10 / all videos per task, inverse model on 2 demos per task (0 videos = BC; 11 tasks x 3 cameras x 3 seeds)."
tokenizer: runs/tokenizer/experiments
forwards:
  - {name: videos_2, config: configs/forward/experiments.yaml, overrides: {data.episodes_per_task: 2, train.progress: false}}
  - {name: videos_5, config: configs/forward/experiments.yaml, overrides: {data.episodes_per_task: 5, train.progress: false}}
  - {name: videos_10, config: configs/forward/experiments.yaml, overrides: {data.episodes_per_task: 10, train.progress: false}}
  - {name: videos_all, path: runs/forward/experiments}
inverse_overrides: {data.episodes_per_task: 2, train.progress: false}
runs:
  - {name: bc_videos_0, method: BC (no video), x: "0", inverse: configs/inverse/experiments_bc.yaml,
     overrides: {train.steps: 1300}}
  - {name: amplify_videos_2, method: AMPLIFY, x: "2", forward: videos_2, inverse: configs/inverse/experiments.yaml,
     overrides: {train.steps: 1000, finetune_steps: 300}}
  - {name: amplify_videos_5, method: AMPLIFY, x: "5", forward: videos_5, inverse: configs/inverse/experiments.yaml,
     overrides: {train.steps: 1000, finetune_steps: 300}}
  - {name: amplify_videos_10, method: AMPLIFY, x: "10", forward: videos_10, inverse: configs/inverse/experiments.yaml,
     overrides: {train.steps: 1000, finetune_steps: 300}}
  - {name: amplify_videos_all, method: AMPLIFY, x: all, forward: videos_all, inverse: configs/inverse/experiments.yaml,
     overrides: {train.steps: 1000, finetune_steps: 300}}
eval: configs/eval/avdc.yaml
eval_overrides: {seeds: 3, progress: false}
x_label: videos per task (forward model)
out_dir: runs/experiments/video_scaling_cpu
