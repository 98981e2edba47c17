# The paper's tokenizer (Table "Hyperparameters", the model defaults): hidden 768, 2 encoder layers,
# 8 heads, FSQ [8, 8, 6, 5], 15 codes, 15 x 15 window, on two views weighted 0.9 / 0.1.
base: ../common/paper.yaml
model:
  num_views: 2
train:
  steps: 50000
  clip_grad: null  # the reference does not clip the tokenizer's gradients
out_dir: runs/tokenizer/paper
