# The pixel-space regression baseline (ATM-style) with the tiny forward model's conditioning,
# width, depth and schedule, on the same data.
data:
  data: runs/main/data/metaworld
  tracks: runs/main/tracks/sim
  views: [corner]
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
out_dir: runs/regressor/tiny
