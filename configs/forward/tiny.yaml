# Tiny forward model for CPU, on the main job's Meta-World data and the tiny tokenizer
# (train it first: `amplify-wm train tokenizer --config configs/tokenizer/tiny.yaml`).
# ImageNet ResNet-18 weights cannot be fetched offline, so the image encoder learns: the compact
# CNN trained end to end with +-4 px shifts (ahead of a frozen random ResNet-18 per CPU minute).
# The frozen random ResNet-18 (7 x 7 tokens at 224 px, cached once) stays the ablation
# (--model.cond.vision_arch resnet18 --model.cond.vision_frozen true --model.cond.augment_shift 0);
# put resnet18-f37072fd.pth in the torch hub cache for the paper's frozen ImageNet encoder.
base: ../common/tiny.yaml
model:
  cond: {vision_weights: none, vision_frozen: false, vision_arch: cnn, augment_shift: 4}
  layers: 4
out_dir: runs/forward/tiny
