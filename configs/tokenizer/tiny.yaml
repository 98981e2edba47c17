# Tiny tokenizer for CPU (minutes on 2 cores): the paper's architecture at hidden 128, on the main
# job's `sim` tracks. Three switches leave the zero-motion plateau where the paper's recipe ends a
# CPU budget (docs/RESULTS.md, "Leaving the zero-motion plateau"), and a step costs ~1/6 as much;
# `scripts/experiments/tokenizer_ablation.sh` turns them back off for its base. A fourth, `decode`,
# changes only how the classes become tracks.
base: ../common/tiny.yaml
model:
  point_embedding: position   # paper: learned (one free vector per point id)
  train_points: 64            # paper: all 400 points decoded in training (validation always decodes all)
  moving_point_fraction: 0.5  # paper: no sampling
  # paper: argmax. A moving point-step takes the expected displacement under the decoder's classes
  # (docs/RESULTS.md, "Decoding the plan by expected displacement"); reports score argmax beside it.
  decode: expected_moving
train: {steps: 1200, batch_size: 16, eval_every: 400, save_every: 400}
out_dir: runs/tokenizer/tiny
