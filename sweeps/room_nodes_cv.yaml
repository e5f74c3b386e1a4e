# The learnable-room-node graph (model=room_nodes): step size, weight decay (the pull back to CLIP) and the
# loss temperature, by the 5-fold CV objective over the train and val objects (the epoch is chosen inside
# each trial by the same folds). Never a test metric.
#   python -m cg.sweep sweeps/room_nodes_cv.yaml [arch=rn50] [--n-trials N]
objective: best_val_cv_mAP
direction: maximize
n_trials: 20
sampler: {name: tpe, seed: 0, n_startup_trials: 8}
pruner: {name: none}
params:
  train.lr: {type: float, low: 0.001, high: 0.3, log: true}
  train.weight_decay: {type: float, low: 0.000001, high: 0.1, log: true}
  loss.temperature: {type: float, low: 0.02, high: 1.0, log: true}
overrides:
  - method=clipgraphs
  - model=room_nodes
  - selection=cv
  - arch=vit
  - features=released_text
  - train.epochs=150
  - train.progress=false
  - train.tsne=false
