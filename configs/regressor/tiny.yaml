# The pixel-space regression baseline (ATM-style) with the tiny forward model's conditioning,
# width, depth and schedule, on the same data.
data:
  data: runs/main/data/metaworld
  tracks: runs/main/tracks/sim
  views: [corner]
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
out_dir: runs/regressor/tiny
