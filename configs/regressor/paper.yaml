# The regression baseline at the paper's forward-model scale (same conditioning and schedule).
data:
  source: libero
  data: data/libero/libero_90
  tracks: data/tracks/cotracker
  views: [agentview, eye_in_hand]
text:
  name: t5
model:
  cond:
    num_views: 2
train:
  steps: 25000
  batch_size: 256
  grad_accum: 4
  lr: 1.0e-4
  warmup_steps: 1000
out_dir: runs/regressor/paper
