# The paper's inverse dynamics model (Table "Hyperparameters", the model defaults): 4 layers,
# 8 heads, hidden 768, dropout 0.1, frozen ImageNet ResNet-18 (7 x 7 tokens per view at 224 px;
# its tokens are cached once), Gaussian head (truncated normal, std 0.1), gamma 0.99, 16-step
# chunks, on LIBERO's two views. Parameters: 69.0M = 11.2M frozen ResNet-18 + 57.8M (56.7M decoder
# + projections). The paper's 57M is the model without the frozen encoder (the reference's
# InverseDynamics reads image tokens from a separate one): 57.8M, +1.4% (`benchmarks/param_counts.py`;
# docs/RESULTS.md "Parameter counts"). Needs resnet18-f37072fd.pth in the torch hub cache.
# The paper trains 75k steps; the split between phase 1 (tokenizer codes) and phase 2 (forward
# plans) is not given: ours is 50k + 25k.
base: ../common/paper.yaml
tokenizer: runs/tokenizer/paper
forward: runs/forward/paper
model: {vision: {num_views: 2}}
train: {steps: 50000}
finetune_steps: 25000
out_dir: runs/inverse/paper
