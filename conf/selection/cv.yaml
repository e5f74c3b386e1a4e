# k seeded folds over the train and val objects together (never the test objects): each candidate is
# fitted on k-1 folds and scored on the one left out; the best mean wins and is refitted on all of them.
# For trained graph models the candidate is the epoch (one model per fold, then a refit that long).
_target_: cg.train.selection.CrossValidation
folds: 5
seed: ${seed}
