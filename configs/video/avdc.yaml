# AVDC's Meta-World model (Ko et al. 2023, flow-diffusion/AVDC UnetMW), the model and `train`
# defaults: 128 x 128 frames, 1 + 7 frames over the 16 track steps, 128 base channels with
# multipliers 1-5, 2 ResNet blocks per level down and 3 up, spatial self-attention at downsampling
# factors 8 and 16, the resampler's mean added to the timestep embedding; 100-step cosine schedule,
# v-prediction, min-SNR 5, Adam 1e-4, clip 1.0, EMA 0.999, CFG dropout 0.1. 201.08M parameters
# text only, 201.15M with the experiments tokenizer's codes; AVDC's UnetMW: 201.09M.
# A GPU preset: at batch 16, bf16 where the GPU supports it (train.mixed_precision auto). It
# diffuses the frames themselves (model.target frames, AVDC's), not the CPU presets' change from
# the first frame (target residual).
base: ../common/experiments_data.yaml
tokenizer: runs/tokenizer/experiments
train: {steps: 100000, eval_every: 5000, eval_batches: 20, save_every: 2500, num_workers: 4}
out_dir: runs/video/avdc
