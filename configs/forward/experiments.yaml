# The forward model of the experiments (world-model issue) on the experiments dataset: one view
# per sample from any of the three cameras (view_samples), the experiments tokenizer's codes,
# and an image encoder that learns - no pretrained weights can be fetched here - the compact CNN
# (8 x 8 tokens at 128 px) trained end to end with random-shift augmentation (+-4 px). The
# frozen random ResNet-18 of the tiny preset stays the ablation (model.cond.vision_arch
# resnet18, vision_frozen true); frozen ImageNet weights stay the paper preset's choice.
data:
  data: data/metaworld_experiments
  tracks: data/tracks/sim_experiments
  views: [corner, corner2, corner3]
  view_samples: true
  val_fraction: 0.2
tokenizer: runs/tokenizer/experiments
model:
  cond:
    vision_weights: none
    vision_frozen: false
    vision_arch: cnn
    augment_shift: 4
  hidden: 128
  layers: 4
  heads: 4
  dropout: 0.0
train:
  steps: 1500
  batch_size: 32
  grad_accum: 1
  lr: 1.0e-3
  warmup_steps: 100
  eval_every: 500
  eval_batches: 40   # 1280 held-out windows per curve point; `eval forward` scores them all
  save_every: 250
  log_every: 50
  num_workers: 1
out_dir: runs/forward/experiments
