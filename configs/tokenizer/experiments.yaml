# The tokenizer of the experiments (world-model issue) on the experiments dataset
# (configs/data/metaworld_experiments.yaml): each camera's episode is its own single-view
# sample (view_samples), so one model serves corner, corner2 and corner3 and triples the data;
# every camera of a held-out episode is held out with it (5 of 25 episodes per task).
# Architecture as the paper's at hidden 128 (CPU); plain cross-entropy as the paper.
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
train:
  steps: 2000   # ~37 min on 2 cores (1.1 s per step)
  batch_size: 32
  grad_accum: 1
  lr: 1.0e-3
  warmup_steps: 200
  eval_every: 500
  eval_batches: 40   # 1280 held-out windows per curve point; `eval tokenizer` scores them all
  save_every: 500
  log_every: 50
  num_workers: 1
out_dir: runs/tokenizer/experiments
