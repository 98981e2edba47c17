# The policy part of the main job (`amplify-wm run`, which fills in its tokenizer, forward model
# and data): AMPLIFY vs BC on 2 demos per task beside the scripted expert, tiny models and a
# CI-sized evaluation - a check that the branch works end to end, not a result. After
# `amplify-wm run` it also runs on its own:
#   amplify-wm experiment policy --config configs/experiments/main.yaml
name: main
description: "The main job: AMPLIFY vs BC (tiny inverse models, 2 demos per task) beside the scripted expert."
tokenizer: runs/main/tokenizer/model
forwards:
  - {name: main, path: runs/main/forward/model}
data: {data: runs/main/data/metaworld, tracks: runs/main/tracks/sim, views: [corner]}
cache_dir: runs/main/cache
stages_dir: runs/main/policy/stages
out_dir: runs/main/policy
runs:
  - {name: amplify, method: AMPLIFY, x: "2 demos", forward: main, inverse: configs/inverse/tiny.yaml, overrides: {train.steps: 300, finetune_steps: 100}}
  - {name: bc, method: BC, x: "2 demos", inverse: configs/inverse/tiny.yaml, overrides: {model.use_codes: false, tokenizer: null, forward: null, finetune_steps: 0, train.steps: 400}}
eval: configs/eval/fast.yaml
eval_overrides: {tasks: [button-press, door-close, handle-press, door-open], seeds: 3, progress: true}
x_label: training data
