# The released room, softened by Housekeep's annotations: (1 - w) one-hot released room + w soft room scores
# (labels=housekeep_soft's). Read for the training (and selection) objects only; adapter methods only.
_target_: cg.train.labels.MixedLabels
housekeep_weight: 0.25
min_agreement: null
