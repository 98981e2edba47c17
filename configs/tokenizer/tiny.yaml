# Tiny tokenizer for CPU (minutes on 2 cores): the paper's architecture with hidden 128, trained on
# the main job's Meta-World `sim` tracks (`amplify-wm run` writes them).
# Three switches deviate from the paper (docs/RESULTS.md, "Leaving the zero-motion plateau"): with
# the paper's recipe a CPU budget ends on zero motion (every point predicted static); decoding 64
# points per training window, half of them drawn from the points that move, and embedding each
# point by its position reach the moving points within minutes (and a step costs ~1/6 as much).
# `scripts/experiments/tokenizer_ablation.sh` turns them back off for its base.
base: ../common/tiny.yaml
model:
  point_embedding: position   # paper: learned (one free vector per point id)
  train_points: 64            # paper: all 400 points decoded in training (validation always decodes all)
  moving_point_fraction: 0.5  # paper: no sampling
train: {steps: 1200, batch_size: 16, eval_every: 400, save_every: 400}
out_dir: runs/tokenizer/tiny
