# CLIP ResNet-50 with OpenAI's weights
name: rn50
model: RN50
pretrained: openai
weights: null  # path to a local open_clip state dict, used instead of the hub tag
dim: 1024
released_text: clip_RN50  # stem of the released text-embedding files for this backbone
