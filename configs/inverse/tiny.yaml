# Tiny inverse dynamics model for CPU, on the main job's Meta-World data, the tiny tokenizer and
# the tiny forward model (train those first: configs/tokenizer/tiny.yaml, configs/forward/tiny.yaml).
# Phase 1 on the tokenizer's codes of the true tracks, phase 2 on the forward model's greedy
# plans. The image encoder is the compact CNN trained end to end (no pretrained weights offline).
# Actions are Meta-World's, already in [-1, 1]: used as stored (model.action_norm none).
base: ../common/tiny.yaml
tokenizer: runs/tokenizer/tiny
forward: runs/forward/tiny
model:
  vision: {vision_weights: none, vision_frozen: false, vision_arch: cnn, vision_width: 64}
  layers: 2
finetune_steps: 200
out_dir: runs/inverse/tiny
