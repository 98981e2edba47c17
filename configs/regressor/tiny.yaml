# The pixel-space regression baseline (ATM-style) with the tiny forward model's conditioning,
# width, depth and schedule, on the same data.
base: ../common/tiny.yaml
model:
  cond: {vision_weights: none, vision_frozen: false, vision_arch: cnn, augment_shift: 4}
  layers: 4
out_dir: runs/regressor/tiny
