# The paper's tokenizer (Table "Hyperparameters"): hidden 768, 2 encoder layers, 8 heads,
# FSQ [8, 8, 6, 5], 15 codes, 15 x 15 window, lr 1e-4, dropout 0.1.
# LIBERO-style two views weighted 0.9 / 0.1: point data.data / data.tracks at your files.
data:
  source: libero
  data: data/libero/libero_90
  tracks: data/tracks/cotracker
  views: [agentview, eye_in_hand]
model:
  num_views: 2
# Optimisation as the paper and the reference: total batch 256 = 64 per process x 4 accumulation
# on one GPU (on N GPUs keep batch_size x grad_accum x N = 256, e.g. 8 GPUs: 32 x 1), AdamW
# lr 1e-4, betas (0.9, 0.95), no weight decay, constant lr after warm-up.
train:
  steps: 50000
  batch_size: 64
  grad_accum: 4
  lr: 1.0e-4
  betas: [0.9, 0.95]
  weight_decay: 0.0
  schedule: constant
  warmup_steps: 1000
  clip_grad: null  # the reference does not clip the tokenizer's gradients
out_dir: runs/tokenizer/paper
