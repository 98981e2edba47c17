# A CPU-sized experiment of the same machinery (the tests run it on their fixture data): few-shot
# on the main job's data with the tiny presets, a forward model trained here on 1 video per task.
#   amplify-wm experiment policy --config configs/experiments/tiny.yaml
name: tiny
description: "Tiny: AMPLIFY vs BC on 1 demo per task (main job data), CI-sized evaluation."
tokenizer: runs/tokenizer/tiny
forwards:
  - {name: videos_1, config: configs/forward/tiny.yaml, overrides: {data.episodes_per_task: 1}}
inverse_overrides: {data.episodes_per_task: 1, train.steps: 200}
forward_overrides: {train.steps: 200}
runs:
  - {name: amplify_k1, method: AMPLIFY, x: "1", forward: videos_1, inverse: configs/inverse/tiny.yaml, overrides: {finetune_steps: 100}}
  - {name: bc_k1, method: BC, x: "1", inverse: configs/inverse/tiny.yaml, overrides: {model.use_codes: false, tokenizer: null, forward: null, finetune_steps: 0}}
eval: configs/eval/fast.yaml
eval_overrides: {video: false}
x_label: demos per task
stages_dir: runs/experiments/stages_tiny
out_dir: runs/experiments/tiny
