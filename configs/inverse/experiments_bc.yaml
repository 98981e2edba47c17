# Behaviour cloning baseline of the experiments: the inverse model of experiments.yaml without
# motion codes (model.use_codes false; the paper's "inverse only"), so no tokenizer and no
# forward model; everything else, data and optimisation included, is the same.
data:
  data: data/metaworld_experiments
  tracks: data/tracks/sim_experiments
  views: [corner, corner2, corner3]
  view_samples: true
  val_fraction: 0.2
tokenizer: null
forward: null
model:
  use_codes: false
  vision:
    vision_weights: none
    vision_frozen: false
    vision_arch: cnn
    augment_shift: 4
  hidden: 128
  layers: 4
  heads: 4
  dropout: 0.0
train:
  steps: 3000
  batch_size: 32
  grad_accum: 1
  lr: 1.0e-3
  warmup_steps: 100
  eval_every: 500
  eval_batches: 40
  save_every: 250
  log_every: 50
  num_workers: 1
finetune_steps: 0
out_dir: runs/inverse/experiments_bc
