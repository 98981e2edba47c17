# The forward model on the generated libero_object dataset and tokenizer, both views per sample,
# the compact CNN. It sees the videos of all 10 tasks (zero-shot hides only actions).
base: ../common/libero_object.yaml
tokenizer: runs/tokenizer/libero_object
model:
  cond: {num_views: 2, vision_weights: none, vision_frozen: false, vision_arch: cnn, augment_shift: 4}
  layers: 4
out_dir: runs/forward/libero_object
