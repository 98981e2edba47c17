# AVDC's Meta-World model (Ko et al. 2023, flow-diffusion/AVDC UnetMW): the model and `train`
# defaults (128 x 128 frames, 1 + 7 frames, 128 channels x (1-5), 100-step cosine schedule,
# v-prediction, EMA, CFG dropout 0.1). 201.15M parameters with the experiments tokenizer's codes
# (AVDC's UnetMW: 201.09M). A GPU preset: batch 16, bf16 where the GPU supports it.
base: ../common/experiments_data.yaml
tokenizer: runs/tokenizer/experiments
train: {steps: 100000, eval_every: 5000, eval_batches: 20, save_every: 2500, num_workers: 4}
out_dir: runs/video/avdc
