# The motion tokenizer on the generated libero_object dataset (issue 19, item 6):
#   amplify-wm data libero --suite libero_object --out_dir data/libero_object --episodes 10
#   amplify-wm tracks --source libero --data data/libero_object --tracker sim --out_dir data/tracks/libero_object_sim
# Both of LIBERO's views tokenized together, as the paper's LIBERO models take them (agentview and
# eye_in_hand, one code sequence per window). Frames and tracks in the true view (flip_vertical,
# recorded in the track files). The architecture and switches of the experiments
# preset (configs/tokenizer/experiments.yaml; 64 decoded points per window, half of them moving,
# position point embeddings - ours, not the paper's), trained for 1500 steps (1.1 s a step on one thread: two views): CPU scale.
data:
  source: libero
  data: data/libero_object
  tracks: data/tracks/libero_object_sim
  views: [agentview, eye_in_hand]
  view_samples: false
  val_fraction: 0.2
model:
  num_views: 2
  hidden: 128
  heads: 4
  dropout: 0.0
  point_embedding: position   # paper: learned
  train_points: 64            # paper: all 400 points (validation and `eval tokenizer` decode all)
  moving_point_fraction: 0.5  # paper: no sampling
train:
  steps: 1500
  batch_size: 32
  grad_accum: 1
  lr: 1.0e-3
  warmup_steps: 200
  eval_every: 500
  eval_batches: 40
  save_every: 500
  log_every: 50
  num_workers: 1
out_dir: runs/tokenizer/libero_object
