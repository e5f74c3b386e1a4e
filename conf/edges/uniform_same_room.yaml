# Ablation: type-3 edges at a constant 0.6 instead of U(0.5, 0.7)
defaults:
  - paper
  - _self_
spec:
  same_room: {mode: constant, value: 0.6}
