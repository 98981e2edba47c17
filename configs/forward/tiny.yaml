# Tiny forward model for CPU, on the main job's Meta-World data and the tiny tokenizer
# (train it first: `amplify-wm train tokenizer --config configs/tokenizer/tiny.yaml`).
# ImageNet ResNet-18 weights cannot be fetched offline, so the image encoder is a frozen,
# randomly initialised ResNet-18 (7 x 7 tokens at 224 px, cached once); put
# resnet18-f37072fd.pth in the torch hub cache and set model.cond.vision_weights imagenet for
# the paper's encoder.
data:
  data: runs/main/data/metaworld
  tracks: runs/main/tracks/sim
  views: [corner]
tokenizer: runs/tokenizer/tiny
model:
  cond:
    vision_weights: none
  hidden: 128
  layers: 4
  heads: 4
  dropout: 0.0
train:
  steps: 600
  batch_size: 32
  grad_accum: 1
  lr: 1.0e-3
  warmup_steps: 100
  eval_every: 300
  save_every: 300
  log_every: 50
out_dir: runs/forward/tiny
