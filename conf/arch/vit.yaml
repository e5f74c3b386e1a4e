# CLIP ViT-H/14 trained on LAION-2B (the paper's best backbone)
name: vit
model: ViT-H-14
pretrained: laion2b_s32b_b79k
weights: null  # path to a local open_clip state dict, used instead of the hub tag
dim: 1024
released_text: clip_ViT-H_14  # stem of the released text-embedding files for this backbone
