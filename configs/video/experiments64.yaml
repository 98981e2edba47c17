# The video branch at a resolution where the arm's motion is visible: the tiny preset at 64 x 64
# frames, with self-attention on the 8 x 8 map (factor 8, as AVDC's lowest maps): 32 channels x
# (1, 2, 2, 2), 2.93M parameters with codes, the first-frame switch (target residual; AVDC's
# `frames` with --model.target frames, docs/RESULTS.md "The first-frame switch"). Sized to train in
# <= 2 h per model on 2 CPU cores; resumable (--train.resume true), so a run stopped anywhere
# continues from its last save. T5's token states with --text.name t5 and local weights.
#   amplify-wm train video --config configs/video/experiments64.yaml
#   amplify-wm train video --config configs/video/experiments64.yaml --model.use_motion false \
#     --tokenizer null --out_dir runs/video/experiments64_text           # the text-only AVDC baseline
# A second training seed: --train.seed 1 --out_dir runs/video/experiments64_s1 (and _text_s1).
base: tiny.yaml
model:
  image_size: [64, 64]
  channel_mults: [1, 2, 2, 2]
  attention_factors: [8]
train:
  steps: 1200
  warmup_steps: 100
  eval_batches: 5
  save_every: 50
  # bf16 autocast where the hardware runs it natively (our switch, not AVDC's, which trains in fp32):
  # convolutions and matmuls in bf16 on a CPU's AVX-512 BF16 or AMX (or a GPU), weights and optimiser
  # in fp32; 1.76x faster per step on such a CPU, gradients within 0.6 % (benchmarks/bench_video_precision.py).
  # On a CPU without it (AVX2 only) bf16 is emulated, a step 24x slower than fp32, so this trains in
  # fp32 there.
  mixed_precision: bf16_native
out_dir: runs/video/experiments64
