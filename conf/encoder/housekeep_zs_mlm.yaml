# Housekeep's ZS-MLM (3 extra rooms dropped) object-room score matrix
name: housekeep_zs_mlm
source:
  _target_: cg.evaluate.baselines.HousekeepMatrixScores
  name: zs-mlm
