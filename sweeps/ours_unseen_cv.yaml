# The recommended unseen recipe's settings, the label weight among them, searched by the category-held-out
# 5-fold CV objective over the train and val objects (+experiment=ours_unseen: selection=cv_category,
# labels=mixed; each trial fixes one setting, so its CV mAP is the objective). Never a test metric.
#   python -m cg.sweep sweeps/ours_unseen_cv.yaml [arch=rn50] [--n-trials N]
objective: best_val_cv_mAP
direction: maximize
n_trials: 30
sampler: {name: tpe, seed: 0, n_startup_trials: 10}
pruner: {name: none}  # one CV score per trial: nothing to prune on
params:
  labels.housekeep_weight: {type: float, low: 0.0, high: 0.6}
  method.search.pull: {type: float, low: 0.0001, high: 10.0, log: true}
  method.search.temperature: {type: float, low: 0.005, high: 0.2, log: true}
overrides:
  - +experiment=ours_unseen
  - arch=vit
  - features=released_text
