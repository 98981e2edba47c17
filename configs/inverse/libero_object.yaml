# AMPLIFY's inverse model on the generated libero_object dataset (issue 19, item 6): both views
# (agentview + eye_in_hand) and LIBERO's 9-d proprio (7 joints + 2 gripper) -> chunks of 16 of its
# 7-d OSC actions (already in [-1, 1]: action_norm none). Phase 1 on the libero_object tokenizer's
# codes of the true (sim) tracks, phase 2 on the forward model's greedy plans; the compact CNN
# trained end to end with +-4 px shifts, as configs/inverse/experiments.yaml.
data:
  source: libero
  data: data/libero_object
  tracks: data/tracks/libero_object_sim
  views: [agentview, eye_in_hand]
  view_samples: false
  val_fraction: 0.2
tokenizer: runs/tokenizer/libero_object
forward: runs/forward/libero_object
model:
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
  steps: 1200
  batch_size: 32
  grad_accum: 1
  lr: 1.0e-3
  warmup_steps: 100
  eval_every: 400
  eval_batches: 20
  save_every: 200
  log_every: 50
  num_workers: 1
finetune_steps: 400
finetune_lr: 3.0e-4
out_dir: runs/inverse/libero_object
