# The motion tokenizer on the generated libero_object dataset, both views tokenized together (one
# code sequence per window), the experiments preset's switches; 1.1 s a step on one thread.
base: ../common/libero_object.yaml
model:
  num_views: 2
  point_embedding: position   # paper: learned
  train_points: 64            # paper: all 400 points (validation and `eval tokenizer` decode all)
  moving_point_fraction: 0.5  # paper: no sampling
train: {steps: 1500, warmup_steps: 200, eval_every: 500, eval_batches: 40, save_every: 500}
out_dir: runs/tokenizer/libero_object
