# @package _global_
# Ours, the graph with learnable room nodes (model=room_nodes) at the settings of sweeps/room_nodes_cv.yaml
# (5-fold CV over Housekeep's train and val objects). selection=cv chooses the epoch by the same folds.
defaults:
  - override /model: room_nodes
train:
  lr: 0.01
