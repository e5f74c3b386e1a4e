# Housekeep's GloVe-CM object-room score matrix
name: housekeep_glove_cm
source:
  _target_: cg.evaluate.baselines.HousekeepMatrixScores
  name: glove-cm
