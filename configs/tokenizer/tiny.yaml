# Tiny tokenizer for CPU (minutes on 2 cores): the paper's architecture with hidden 128,
# trained on the main job's Meta-World `sim` tracks (`amplify-wm run` writes them).
data:
  data: runs/main/data/metaworld
  tracks: runs/main/tracks/sim
  views: [corner]
model:
  hidden: 128
  heads: 4
  dropout: 0.0
train:
  steps: 1200
  batch_size: 16
  grad_accum: 1
  lr: 1.0e-3
  warmup_steps: 100
  eval_every: 400
  save_every: 400
  log_every: 50
out_dir: runs/tokenizer/tiny
