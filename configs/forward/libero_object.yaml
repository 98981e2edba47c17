# The forward model on the generated libero_object dataset: both views per sample, the
# libero_object tokenizer's codes, and the experiments preset's compact CNN. It sees the videos of
# all 10 tasks: in the zero-shot split only the inverse models lose the held-out tasks' actions.
#   amplify-wm train forward --config configs/forward/libero_object.yaml
base: ../common/libero_object.yaml
tokenizer: runs/tokenizer/libero_object
model:
  cond: {num_views: 2, vision_weights: none, vision_frozen: false, vision_arch: cnn, augment_shift: 4}
  layers: 4
out_dir: runs/forward/libero_object
