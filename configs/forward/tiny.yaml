# Tiny forward model for CPU, on the main job's data and the tiny tokenizer (train it first). No
# ImageNet weights offline, so the image encoder learns: the compact CNN, end to end, +-4 px
# shifts. Ablation: --model.cond.vision_arch resnet18 --model.cond.vision_frozen true
# --model.cond.augment_shift 0 (frozen random ResNet-18); the paper's encoder: configs/forward/paper.yaml.
base: ../common/tiny.yaml
model:
  cond: {vision_weights: none, vision_frozen: false, vision_arch: cnn, augment_shift: 4}
  layers: 4
out_dir: runs/forward/tiny
