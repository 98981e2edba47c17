# The tokenizer of the experiments, on the experiments dataset: the paper's architecture at hidden
# 128 with the tiny preset's three switches, which at equal CPU time leave the zero-motion plateau
# where the paper's recipe stays (docs/RESULTS.md, "Leaving the zero-motion plateau").
base: ../common/experiments.yaml
model:
  point_embedding: position   # paper: learned
  train_points: 64            # paper: all 400 points (validation and `eval tokenizer` decode all)
  moving_point_fraction: 0.5  # paper: no sampling
train:
  steps: 4000   # 64 sampled points: ~0.36 CPU-s per step on one thread (all 400 points: ~2 CPU-s)
  warmup_steps: 200
  eval_every: 1000
  save_every: 1000
out_dir: runs/tokenizer/experiments
