# The tokenizer of the experiments (world-model issue) on the experiments dataset
# (configs/data/metaworld_experiments.yaml): each camera's episode is its own single-view
# sample (view_samples), so one model serves corner, corner2 and corner3 and triples the data;
# every camera of a held-out episode is held out with it (5 of 25 episodes per task).
# Architecture as the paper's at hidden 128 (CPU); plain cross-entropy as the paper. Two switches
# deviate (issue 17; docs/RESULTS.md, "Leaving the zero-motion plateau"): 64 decoded points per
# training window, half of them moving, and position point embeddings. At equal CPU time they
# leave the zero-motion plateau where the paper's recipe stays, and a step costs ~1/5 as much.
data:
  data: data/metaworld_experiments
  tracks: data/tracks/sim_experiments
  views: [corner, corner2, corner3]
  view_samples: true
  val_fraction: 0.2
model:
  num_views: 1
  hidden: 128
  heads: 4
  dropout: 0.0
  point_embedding: position   # paper: learned
  train_points: 64            # paper: all 400 points (validation and `eval tokenizer` decode all)
  moving_point_fraction: 0.5  # paper: no sampling
train:
  steps: 4000   # 64 sampled points: ~0.36 CPU-s per step on one thread (all 400 points: ~2 CPU-s)
  batch_size: 32
  grad_accum: 1
  lr: 1.0e-3
  warmup_steps: 200
  eval_every: 1000
  eval_batches: 40   # 1280 held-out windows per curve point; `eval tokenizer` scores them all
  save_every: 1000
  log_every: 50
  num_workers: 1
out_dir: runs/tokenizer/experiments
