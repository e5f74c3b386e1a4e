# Ablation: no type-5 edges to the wrong rooms
defaults:
  - paper
  - _self_
spec:
  wrong_room: {enabled: false}
