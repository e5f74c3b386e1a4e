# Ablation: keep type-5 edges with the magnitude of the negative soft score instead of clamping them to 0
defaults:
  - paper
  - _self_
negative_weights: abs
