# The paper's forward model (Table "Hyperparameters", the model defaults): 8 layers, 8 heads,
# hidden 768, dropout 0.1, frozen ImageNet ResNet-18 (resnet18-f37072fd.pth in the torch hub cache;
# --model.cond.vision_weights timm for the reference's resnet18.a1_in1k), T5-small first-token text
# embedding (t5-small in the Hugging Face cache, or text.path), codes as the frozen tokenizer's code vectors.
base: ../common/paper.yaml
tokenizer: runs/tokenizer/paper
text: {name: t5}
model: {cond: {num_views: 2}}
out_dir: runs/forward/paper
