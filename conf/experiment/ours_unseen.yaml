# @package _global_
# Recommended for unseen categories: anchored room prototypes on the released rooms softened by Housekeep's
# annotations (labels=mixed, weight 0.25), pull and T chosen by 5-fold cross-validation whose folds hold out
# whole categories (selection=cv_category: Housekeep's test objects are categories never seen), then refitted
# on all the train and val objects (never the test objects).
# How it was chosen: of the label weights 0, 0.25 and 0.5, 0.25 had the best category-held-out CV score for
# each of the three backbones (train and val objects only). The test numbers of those variants were also read
# while exploring them, so the recipe is not a blind choice; reports/unseen.md lists each variant.
#   python -m cg.run +experiment=ours_unseen arch=vit
#   python -m cg.run +experiment=ours_unseen arch=vit protocol.split.folds=5 protocol.split.fold=F protocol.split.seed=S
defaults:
  - override /method: prototypes
  - override /selection: cv_category
  - override /labels: mixed
