# AMPLIFY's inverse model on the generated libero_object dataset: both views and LIBERO's 9-d
# proprio -> chunks of 16 of its 7-d OSC actions (already in [-1, 1]: action_norm none).
base: ../common/libero_object.yaml
tokenizer: runs/tokenizer/libero_object
forward: runs/forward/libero_object
model:
  vision: {num_views: 2, vision_weights: none, vision_frozen: false, vision_arch: cnn, augment_shift: 4}
finetune_steps: 400
finetune_lr: 3.0e-4
out_dir: runs/inverse/libero_object
