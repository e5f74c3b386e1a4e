# The three backbones together as one feature: unit rows of each, concatenated and scaled by 1/sqrt(3)
# (a cosine is the mean of the three); every method fits on the 2560-d rows. Released text features only.
name: ensemble_concat
model: null
pretrained: null
weights: null
dim: 2560
released_text: [clip_ViT-H_14, clip_RN50, clip_convnext_base]
combine: concat
