# Housekeep's annotations, one room per object: the room of its highest positive-scored receptacle.
# Read for the training (and selection) objects only; test objects are still scored on the released truth.
_target_: cg.train.labels.HousekeepTop
min_agreement: null
