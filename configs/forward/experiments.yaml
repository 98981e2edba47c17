# The forward model of the experiments, on the experiments dataset and tokenizer, with the compact
# CNN (8 x 8 tokens at 128 px) trained end to end with +-4 px shifts: no pretrained weights here.
base: ../common/experiments.yaml
tokenizer: runs/tokenizer/experiments
model:
  cond: {vision_weights: none, vision_frozen: false, vision_arch: cnn, augment_shift: 4}
  layers: 4
out_dir: runs/forward/experiments
