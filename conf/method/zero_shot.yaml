# Untuned similarity of the test queries to the room features, for the same features and protocol
name: zero_shot
prepare:
  _target_: cg.train.pipeline.prepare_zero_shot
  _partial_: true
