# Untuned similarity of the test queries to the room features, for the same features and protocol
name: zero_shot
runner:
  _target_: cg.train.pipeline.run_zero_shot
  _partial_: true
