# The paper's forward model (Table "Hyperparameters"): 8 layers, 8 heads, hidden 768, frozen
# ImageNet ResNet-18 (7 x 7 tokens per view at 224 px), T5-small first-token text embedding,
# batch 256 x 4 accumulation, lr 1e-4, dropout 0.1. Needs resnet18-f37072fd.pth in the torch hub
# cache and t5-small in the Hugging Face cache (or text.path pointing at a local copy).
data:
  source: libero
  data: data/libero/libero_90
  tracks: data/tracks/cotracker
  views: [agentview, eye_in_hand]
tokenizer: runs/tokenizer/paper
text:
  name: t5
model:
  cond:
    num_views: 2
train:
  steps: 25000
  batch_size: 256
  grad_accum: 4
  lr: 1.0e-4
  warmup_steps: 1000
out_dir: runs/forward/paper
