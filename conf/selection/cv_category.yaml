# cv whose folds hold out whole coarse categories (keys.json's: apparel, toy, ...), as Housekeep's split holds
# out its test categories: a held-out fold shares no category with what was fitted, so the score rewards what
# carries over to new categories (random folds reward learning the known categories' rooms too).
# Each fold gets categories in a seeded order, to the fold with the fewest objects so far; then a refit on all.
_target_: cg.train.selection.CategoryCrossValidation
folds: 5
seed: ${seed}
