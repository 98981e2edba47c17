# Tiny tokenizer for CPU (minutes on 2 cores): the paper's architecture with hidden 128,
# trained on the main job's Meta-World `sim` tracks (`amplify-wm run` writes them).
# Deviates from the paper in three switches (issue 17; docs/RESULTS.md, "Leaving the zero-motion
# plateau"): with the paper's recipe a CPU budget ends on zero motion (every point predicted
# static); decoding 64 points per training window, half of them drawn from the points that move,
# and embedding each point by its position reach the moving points within minutes (and a step
# costs ~1/6 as much). `scripts/experiments/tokenizer_ablation.sh` turns them back off for its base.
data:
  data: runs/main/data/metaworld
  tracks: runs/main/tracks/sim
  views: [corner]
model:
  hidden: 128
  heads: 4
  dropout: 0.0
  point_embedding: position   # paper: learned (one free vector per point id)
  train_points: 64            # paper: all 400 points decoded in training (validation always decodes all)
  moving_point_fraction: 0.5  # paper: no sampling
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
