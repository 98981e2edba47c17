# The paper's forward model (Table "Hyperparameters"): 8 layers, 8 heads, hidden 768, frozen
# ImageNet ResNet-18 (7 x 7 tokens per view at 224 px), T5-small first-token text embedding,
# lr 1e-4, dropout 0.1. Needs resnet18-f37072fd.pth in the torch hub cache (torchvision's
# ImageNet weights, ImageNet mean/std inputs) - or, for the reference's exact encoder,
# --model.cond.vision_weights timm with timm's resnet18.a1_in1k in the Hugging Face cache
# ([0, 1] inputs, no antialiasing) - and t5-small in the Hugging Face cache (or text.path).
# Codes enter as the frozen tokenizer's code vectors (model.code_inputs tokenizer), as the reference.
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
# Optimisation as the paper and the reference: total batch 256 = 64 per process x 4 accumulation
# on one GPU (on N GPUs keep batch_size x grad_accum x N = 256, e.g. 8 GPUs: 32 x 1), AdamW
# lr 1e-4, betas (0.9, 0.95), no weight decay, constant lr after warm-up.
train:
  steps: 25000
  batch_size: 64
  grad_accum: 4
  lr: 1.0e-4
  betas: [0.9, 0.95]
  weight_decay: 0.0
  schedule: constant
  warmup_steps: 1000
  clip_grad: 1.0
out_dir: runs/forward/paper
