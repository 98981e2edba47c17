# The video branch at a resolution where the arm's motion is visible: the tiny preset at 64 x 64,
# self-attention on the 8 x 8 map (factor 8, as AVDC's lowest maps), 2.93M parameters with codes.
# Sized to train in <= 2 h per model on 2 CPU cores; resumable (--train.resume true).
#   amplify-wm train video --config configs/video/experiments64.yaml
#   amplify-wm train video --config configs/video/experiments64.yaml --model.use_motion false \
#     --tokenizer null --out_dir runs/video/experiments64_text           # the text-only AVDC baseline
base: tiny.yaml
model: {image_size: [64, 64], channel_mults: [1, 2, 2, 2], attention_factors: [8]}
# bf16 autocast where the hardware runs it natively (our switch; AVDC trains in fp32): 1.76x faster
# per step on an AVX-512 BF16 or AMX CPU, gradients within 0.6 % (benchmarks/bench_video_precision.py);
# fp32 on a CPU without it, where bf16 is emulated and 24x slower.
train: {steps: 1200, warmup_steps: 100, eval_batches: 5, save_every: 50, mixed_precision: bf16_native}
out_dir: runs/video/experiments64
