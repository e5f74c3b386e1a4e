# The three backbones together, their scores averaged: each backbone's fit (and its selection) runs on its
# own features and the room probabilities are averaged (adapter methods: prototypes, cache, wise).
# Zero-shot: the mean of the three cosines. Released text features only (no image encoder).
name: ensemble_mean
model: null
pretrained: null
weights: null
dim: 2560
released_text: [clip_ViT-H_14, clip_RN50, clip_convnext_base]
combine: mean
