# The video branch at a resolution where the arm's motion is visible (issue 18 item 4): 64 x 64
# frames on the experiments dataset (AVDC's 11 Meta-World tasks x 25 demos x corner/corner2/corner3,
# one camera per sample), the experiments tokenizer's codes of the true tracks, the offline MiniLM's
# token states (T5's with --text.name t5 and local weights). 1 + 4 frames over the 16 track steps.
# AVDC's UNet and conditioning (the model defaults) at 1/4 width: 32 channels x (1, 2, 2, 2),
# 2 ResNet blocks per level down and 3 up, self-attention on the 8 x 8 map (factor 8, as AVDC's
# lowest maps) and in the middle, the resampler's mean added to the timestep embedding: 2.93M
# parameters with codes. Sized to train in <= 2 h per model on 2 CPU cores (RESULTS, issue 18);
# resumable (--train.resume true), so a run stopped anywhere continues from its last save.
#   amplify-wm train video --config configs/video/experiments64.yaml
#   amplify-wm train video --config configs/video/experiments64.yaml --model.use_motion false \
#     --tokenizer null --out_dir runs/video/experiments64_text           # the text-only AVDC baseline
# A second training seed: --train.seed 1 --out_dir runs/video/experiments64_s1 (and _text_s1).
data:
  data: data/metaworld_experiments
  tracks: data/tracks/sim_experiments
  views: [corner, corner2, corner3]
  view_samples: true
  val_fraction: 0.2
tokenizer: runs/tokenizer/experiments
model:
  # Diffuse the change from the first frame (our switch; AVDC's `frames` with --model.target frames).
  # Chosen on the 32 px preset's learning curves (docs/RESULTS.md, "The first-frame switch"); the 64 px
  # models of RESULTS' earlier tables trained with `frames`.
  target: residual
  image_size: [64, 64]
  future_frames: 4
  channels: 32
  channel_mults: [1, 2, 2, 2]
  layers_per_block: 2
  attention_factors: [8]
  attention_head_dim: 16
  norm_groups: 8
  cond_dim: 64
  resampler_latents: 16
  resampler_heads: 4
train:
  steps: 1200
  batch_size: 8
  grad_accum: 1
  lr: 5.0e-4
  warmup_steps: 100
  eval_every: 300
  eval_batches: 5
  save_every: 50
  log_every: 25
  num_workers: 1
  # bf16 autocast where the hardware runs it natively (our switch, not AVDC's, which trains in fp32):
  # convolutions and matmuls in bf16 on a CPU's AVX-512 BF16 or AMX (or a GPU), weights and optimiser in
  # fp32; 1.76x faster per step on such a CPU, gradients within 0.6 % (benchmarks/bench_video_precision.py).
  # On a CPU without it (AVX2 only) bf16 is emulated, a step 24x slower than fp32, so this trains
  # in fp32 there. The step-300 models of RESULTS issue 18 trained in fp32 (--train.mixed_precision no);
  # every later one in bf16, on an AVX-512 BF16 CPU.
  mixed_precision: bf16_native
out_dir: runs/video/experiments64
