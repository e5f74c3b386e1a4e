# @package _global_
# Ours, the graph with learnable room nodes (model=room_nodes) at the best trial of sweeps/room_nodes_cv.yaml
# (12 trials, 5-fold CV over Housekeep's train and val objects, CV mAP 0.659 on ViT-H/14). The epoch is
# chosen by selection= (val: early stopping; cv: the same folds, then a refit).
defaults:
  - override /model: room_nodes
train:
  epochs: 60  # the folds chose epochs 15-40 of 150 (cv on the train and val objects)
  lr: 0.0015
  weight_decay: 0.008
loss:
  temperature: 0.11
