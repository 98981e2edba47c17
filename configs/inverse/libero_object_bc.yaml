# Behaviour cloning on the generated libero_object dataset (issue 19, item 6): the inverse model
# of libero_object.yaml without motion codes (model.use_codes false, the paper's "inverse only"),
# so no tokenizer and no forward model; the same data, views, encoder and optimisation, and as
# many steps as AMPLIFY's two phases together (1200 + 400).
data:
  source: libero
  data: data/libero_object
  tracks: data/tracks/libero_object_sim
  views: [agentview, eye_in_hand]
  view_samples: false
  val_fraction: 0.2
tokenizer: null
forward: null
model:
  use_codes: false
  vision:
    num_views: 2
    vision_weights: none
    vision_frozen: false
    vision_arch: cnn
    augment_shift: 4
  hidden: 128
  layers: 4
  heads: 4
  dropout: 0.0
train:
  steps: 1600
  batch_size: 32
  grad_accum: 1
  lr: 1.0e-3
  warmup_steps: 100
  eval_every: 400
  eval_batches: 20
  save_every: 200
  log_every: 50
  num_workers: 1
finetune_steps: 0
out_dir: runs/inverse/libero_object_bc
