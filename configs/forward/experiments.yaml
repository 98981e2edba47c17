# The forward model of the experiments, on the experiments dataset and the experiments tokenizer's
# codes, with an image encoder that learns - no pretrained weights can be fetched here - the
# compact CNN (8 x 8 tokens at 128 px) trained end to end with random-shift augmentation (+-4 px).
# The frozen random ResNet-18 of the tiny preset's ablation stays an ablation (model.cond.vision_arch
# resnet18, vision_frozen true); frozen ImageNet weights stay the paper preset's choice.
base: ../common/experiments.yaml
tokenizer: runs/tokenizer/experiments
model:
  cond: {vision_weights: none, vision_frozen: false, vision_arch: cnn, augment_shift: 4}
  layers: 4
out_dir: runs/forward/experiments
