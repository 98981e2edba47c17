# Tiny motion-conditioned video model for 2 CPU cores (<= 30 minutes of training), on the
# experiments dataset, its tokenizer's codes and the offline MiniLM's token states. 32 x 32
# frames, 1 + 4 frames over the 16 track steps (AVDC: 1 + 7 at 128 px); AVDC's UNet and
# conditioning at 1/4 width, self-attention on the 8 x 8 map and in the middle: 2.16M parameters.
# The text-only AVDC baseline: --model.use_motion false --tokenizer null --out_dir runs/video/tiny_text
base: ../common/experiments_data.yaml
tokenizer: runs/tokenizer/experiments
# model.target residual: diffuse the change from the first frame (our switch; avdc.yaml keeps AVDC's frames).
model: {target: residual, image_size: [32, 32], future_frames: 4, channels: 32, channel_mults: [1, 2, 2],
        attention_factors: [4], attention_head_dim: 16, norm_groups: 8, cond_dim: 64, resampler_latents: 16,
        resampler_heads: 4}
train: {steps: 600, batch_size: 8, grad_accum: 1, lr: 5.0e-4, warmup_steps: 50, eval_every: 300, eval_batches: 10,
        save_every: 100, log_every: 25, num_workers: 1}
out_dir: runs/video/tiny
