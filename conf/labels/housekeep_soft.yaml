# Housekeep's annotations as soft room scores (mean positive reciprocal rank per room, rows summing to 1).
# Read for the training (and selection) objects only; adapter methods only (the graph needs one room).
_target_: cg.train.labels.HousekeepSoft
min_agreement: null
