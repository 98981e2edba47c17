# In-distribution (targets: AMPLIFY >= 43.1% (AVDC) and >= BC): AMPLIFY and behaviour cloning on
# every demo of the experiments dataset's 11 tasks (20 per task after the validation split), the
# forward model on all videos, beside the scripted expert, on AVDC's protocol (configs/eval/avdc.yaml).
#   amplify-wm experiment policy --config configs/experiments/in_distribution.yaml
name: in_distribution
description: "In-distribution: AMPLIFY vs behaviour cloning on every demo of the 11 AVDC tasks (AVDC protocol)."
tokenizer: runs/tokenizer/experiments
forwards:
  - {name: all_videos, path: runs/forward/experiments}
runs:
  - {name: amplify, method: AMPLIFY, x: all demos, forward: all_videos, inverse: configs/inverse/experiments.yaml}
  - {name: bc, method: BC, x: all demos, inverse: configs/inverse/experiments_bc.yaml}
x_label: demos per task
out_dir: runs/experiments/in_distribution
