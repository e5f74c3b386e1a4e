# CLIP ConvNeXt-Base trained on LAION-400M
name: convnext
model: convnext_base
pretrained: laion400m_s13b_b51k
weights: null  # path to a local open_clip state dict, used instead of the hub tag
dim: 512
released_text: clip_convnext_base  # stem of the released text-embedding files for this backbone
