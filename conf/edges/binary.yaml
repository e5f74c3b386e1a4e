# Ablation: every edge weight 1 (soft scores ignored; type 3 constant)
defaults:
  - paper
  - _self_
spec:
  same_room: {mode: constant, value: 1.0}
  correct_room: {binary: true}
  wrong_room: {binary: true}
negative_weights: abs
