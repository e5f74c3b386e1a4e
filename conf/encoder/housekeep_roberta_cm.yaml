# Housekeep's RoBERTa-CM object-room score matrix
name: housekeep_roberta_cm
source:
  _target_: cg.evaluate.baselines.HousekeepMatrixScores
  name: roberta-cm
