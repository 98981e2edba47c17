# What the experiments' stage presets share: the experiments dataset (one camera per sample, so one
# model serves all three and sees three times the data), width 128, and a CPU schedule.
base: experiments_data.yaml
model: {hidden: 128, heads: 4, dropout: 0.0}
train:
  steps: 1500
  batch_size: 32
  grad_accum: 1
  lr: 1.0e-3
  warmup_steps: 100
  eval_every: 500
  eval_batches: 40   # 1280 held-out windows per curve point; the `eval` commands score them all
  save_every: 250
  num_workers: 1
