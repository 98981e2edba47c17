# The forward model on the generated libero_object dataset (issue 19, item 6): both views per
# sample (agentview + eye_in_hand, as the paper's LIBERO models), the libero_object tokenizer's
# codes, and the compact CNN trained end to end with random-shift augmentation (no pretrained
# weights can be fetched here), as configs/forward/experiments.yaml. It sees the videos of all
# 10 tasks: in the zero-shot split only the inverse models lose the held-out tasks' actions.
#   amplify-wm train forward --config configs/forward/libero_object.yaml
data:
  source: libero
  data: data/libero_object
  tracks: data/tracks/libero_object_sim
  views: [agentview, eye_in_hand]
  view_samples: false
  val_fraction: 0.2
tokenizer: runs/tokenizer/libero_object
model:
  cond:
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
out_dir: runs/forward/libero_object
