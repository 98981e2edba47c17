# Behaviour cloning on libero_object: libero_object.yaml without motion codes (the paper's "inverse
# only"), as many steps as AMPLIFY's two phases (1200 + 400).
base: libero_object.yaml
tokenizer: null
forward: null
model: {use_codes: false}
train: {steps: 1600}
finetune_steps: 0
finetune_lr: null  # no phase 2
out_dir: runs/inverse/libero_object_bc
