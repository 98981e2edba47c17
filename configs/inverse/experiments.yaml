# AMPLIFY's inverse dynamics model of the experiments (policy issue) on the experiments dataset:
# one view per sample from any of the three cameras (view_samples), the experiments tokenizer's
# codes (phase 1), then the experiments forward model's greedy plans (phase 2). Like that
# forward model, the image encoder is the compact CNN trained end to end with random-shift
# augmentation (+-4 px): no pretrained weights can be fetched here. Meta-World's actions are
# already in [-1, 1], so they are used as stored (action_norm none): a min/max of a few-shot
# subset would otherwise shrink the range the policy can act in.
data:
  data: data/metaworld_experiments
  tracks: data/tracks/sim_experiments
  views: [corner, corner2, corner3]
  view_samples: true
  val_fraction: 0.2
tokenizer: runs/tokenizer/experiments
forward: runs/forward/experiments
model:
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
finetune_steps: 1000
finetune_lr: 3.0e-4
out_dir: runs/inverse/experiments
