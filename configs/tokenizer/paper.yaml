# The paper's tokenizer (Table "Hyperparameters"): hidden 768, 2 encoder layers, 8 heads,
# FSQ [8, 8, 6, 5], 15 codes, 15 x 15 window, batch 256 x 4 accumulation, lr 1e-4, dropout 0.1.
# LIBERO-style two views weighted 0.9 / 0.1: point data.data / data.tracks at your files.
data:
  source: libero
  data: data/libero/libero_90
  tracks: data/tracks/cotracker
  views: [agentview, eye_in_hand]
model:
  num_views: 2
train:
  steps: 50000
  batch_size: 256
  grad_accum: 4
  lr: 1.0e-4
  warmup_steps: 1000
out_dir: runs/tokenizer/paper
