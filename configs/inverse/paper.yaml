# The paper's inverse dynamics model (Table "Hyperparameters", the model defaults): 4 layers,
# 8 heads, hidden 768, dropout 0.1, frozen ImageNet ResNet-18 (needs resnet18-f37072fd.pth in the
# torch hub cache), Gaussian head, 16-step chunks, LIBERO's two views. 57.8M parameters without
# the frozen encoder, the paper's 57M (benchmarks/param_counts.py). The paper trains 75k steps
# without saying how they split between the phases: ours is 50k on codes + 25k on plans.
base: ../common/paper.yaml
tokenizer: runs/tokenizer/paper
forward: runs/forward/paper
model: {vision: {num_views: 2}}
train: {steps: 50000}
finetune_steps: 25000
out_dir: runs/inverse/paper
