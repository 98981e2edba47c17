# Tiny inverse dynamics model for CPU, on the main job's data, the tiny tokenizer and forward model
# (train those first): phase 1 on the codes of the true tracks, phase 2 on the forward model's plans.
base: ../common/tiny.yaml
tokenizer: runs/tokenizer/tiny
forward: runs/forward/tiny
model:
  vision: {vision_weights: none, vision_frozen: false, vision_arch: cnn, vision_width: 64}
  layers: 2
finetune_steps: 200
out_dir: runs/inverse/tiny
