# @package _global_
# Recommended for unseen categories: anchored room prototypes, pull and T chosen by 5-fold cross-validation
# over the train and val objects, then refitted on all of them (never the test objects). Fixed by
# cross-validation on Housekeep's 137 train and val objects before any test number was read.
#   python -m cg.run +experiment=ours_unseen arch=vit
#   python -m cg.run +experiment=ours_unseen arch=vit protocol.split.folds=5 protocol.split.fold=F protocol.split.seed=S
defaults:
  - override /method: prototypes
  - override /selection: cv
  - override /labels: released
