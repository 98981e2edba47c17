# AMPLIFY's inverse dynamics model of the experiments: phase 1 on the experiments tokenizer's codes,
# phase 2 on the experiments forward model's greedy plans; the forward model's compact CNN.
# Meta-World's actions are already in [-1, 1], so they are used as stored (action_norm none): a
# min/max of a few-shot subset would otherwise shrink the range the policy can act in.
base: ../common/experiments.yaml
tokenizer: runs/tokenizer/experiments
forward: runs/forward/experiments
model:
  vision: {vision_weights: none, vision_frozen: false, vision_arch: cnn, augment_shift: 4}
train: {steps: 3000}
finetune_steps: 1000
finetune_lr: 3.0e-4
out_dir: runs/inverse/experiments
