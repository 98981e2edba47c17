# Tiny motion-conditioned video model for 2 CPU cores (<= 30 minutes of training), on the
# experiments dataset (one camera per sample), its tokenizer's codes of the true tracks and the
# offline MiniLM's token states. 32 x 32 frames, 1 + 4 frames over the 16 track steps (AVDC: 1 + 7
# at 128 px). AVDC's UNet and conditioning at 1/4 width: 2 ResNet blocks per level down and 3 up,
# self-attention on the 8 x 8 map (factor 4; AVDC's lowest map is 8 x 8 too) and in the middle,
# the resampler's mean added to the timestep embedding: 2.16M parameters, GroupNorm 8.
# The text-only AVDC baseline is the same preset with
#   --model.use_motion false --tokenizer null --out_dir runs/video/tiny_text
base: ../common/experiments_data.yaml
tokenizer: runs/tokenizer/experiments
model:
  target: residual  # diffuse the change from the first frame (our switch; configs/video/avdc.yaml keeps AVDC's frames)
  image_size: [32, 32]
  future_frames: 4
  channels: 32
  channel_mults: [1, 2, 2]
  attention_factors: [4]
  attention_head_dim: 16
  norm_groups: 8
  cond_dim: 64
  resampler_latents: 16
  resampler_heads: 4
train:
  steps: 600
  batch_size: 8
  grad_accum: 1
  lr: 5.0e-4
  warmup_steps: 50
  eval_every: 300
  eval_batches: 10
  save_every: 100
  log_every: 25
  num_workers: 1
out_dir: runs/video/tiny
