# Tiny forward model for CPU, on the main job's Meta-World data and the tiny tokenizer
# (train it first: `amplify-wm train tokenizer --config configs/tokenizer/tiny.yaml`).
# ImageNet ResNet-18 weights cannot be fetched offline, so the image encoder learns: the compact
# CNN below. The frozen random ResNet-18 (7 x 7 tokens at 224 px, cached once) stays the ablation
# (--model.cond.vision_arch resnet18 --model.cond.vision_frozen true --model.cond.augment_shift 0);
# put resnet18-f37072fd.pth in the torch hub cache for the paper's frozen ImageNet encoder.
data:
  data: runs/main/data/metaworld
  tracks: runs/main/tracks/sim
  views: [corner]
tokenizer: runs/tokenizer/tiny
model:
  cond:
    # The compact CNN trained end to end with +-4 px shifts, as the experiments presets (issue 9's
    # encoder study: ahead of a frozen random ResNet-18 per CPU minute; measured again on the
    # main job's data in issue 17). The paper's frozen ImageNet ResNet-18: `configs/*/paper.yaml`.
    vision_weights: none
    vision_frozen: false
    vision_arch: cnn
    augment_shift: 4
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
