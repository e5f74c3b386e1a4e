# Ablation: no type-3 edges between objects of the same room
defaults:
  - paper
  - _self_
spec:
  same_room: {enabled: false}
