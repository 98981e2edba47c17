# What the paper presets share: LIBERO-90's two views (point data.data / data.tracks at your files)
# and the paper's optimisation: total batch 256 = 64 per process x 4 accumulation on one GPU (on N
# GPUs keep batch_size x grad_accum x N = 256), AdamW lr 1e-4, betas (0.9, 0.95), no weight decay.
data:
  source: libero
  data: data/libero/libero_90
  tracks: data/tracks/cotracker
  views: [agentview, eye_in_hand]
train:
  steps: 25000
  batch_size: 64
  grad_accum: 4
  lr: 1.0e-4
  betas: [0.9, 0.95]
  weight_decay: 0.0
  schedule: constant
  warmup_steps: 1000
  clip_grad: 1.0
