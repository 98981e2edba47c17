# The paper's forward model (Table "Hyperparameters", the model defaults): 8 layers, 8 heads,
# hidden 768, frozen ImageNet ResNet-18 (7 x 7 tokens per view at 224 px), T5-small first-token
# text embedding, lr 1e-4, dropout 0.1. Needs resnet18-f37072fd.pth in the torch hub cache
# (torchvision's ImageNet weights, ImageNet mean/std inputs) - or, for the reference's exact
# encoder, --model.cond.vision_weights timm with timm's resnet18.a1_in1k in the Hugging Face cache
# ([0, 1] inputs, no antialiasing) - and t5-small in the Hugging Face cache (or text.path).
# Codes enter as the frozen tokenizer's code vectors (model.code_inputs tokenizer), as the reference.
base: ../common/paper.yaml
tokenizer: runs/tokenizer/paper
text: {name: t5}
model: {cond: {num_views: 2}}
out_dir: runs/forward/paper
