# In-distribution (targets: AMPLIFY >= 43.1% (AVDC) and >= BC on AVDC's protocol): AMPLIFY and
# behaviour cloning, both on every demo of all 11 tasks of the experiments dataset (20 training
# demos per task after the 0.2 validation split), the forward model on all videos; the scripted
# expert on the same 825 seeds (11 tasks x corner, corner2, corner3 x 25) as the reference row.
# The base of the other Meta-World experiments.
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
