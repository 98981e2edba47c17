# What the tiny stage presets share (their data is the main job's, the data defaults): width 128,
# 4 heads, no dropout, 600 CPU steps of 32 windows.
model: {hidden: 128, heads: 4, dropout: 0.0}
train: {steps: 600, batch_size: 32, grad_accum: 1, lr: 1.0e-3, warmup_steps: 100, eval_every: 300, save_every: 300}
