# Unseen categories: test objects never appear in training (Housekeep's 110/27/132 object split).
# protocol.split.folds=5 protocol.split.fold=0..4 switches to k folds over objects.
split:
  _target_: cg.train.protocol.UnseenObjects
  folds: null
  fold: 0
  seed: ${seed}
