# @package _global_
# Ours for unseen categories: the one-parameter propagation model; a scalar needs a larger step size
defaults:
  - override /model: propagation
train:
  lr: 0.05
