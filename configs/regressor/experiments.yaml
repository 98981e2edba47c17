# The regression baseline with the experiments forward model's conditioning (compact CNN trained
# end to end, random shifts), width, depth and schedule, on the same data.
base: ../common/experiments.yaml
model:
  cond: {vision_weights: none, vision_frozen: false, vision_arch: cnn, augment_shift: 4}
  layers: 4
out_dir: runs/regressor/experiments
