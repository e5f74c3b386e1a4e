# Untuned similarity of the test queries to the room features, for the same features and protocol
name: zero_shot
groups: [arch, features, protocol, inference, evaluate]  # the config groups it reads: logged as params, compared by reports
prepare:
  _target_: cg.train.pipeline.prepare_zero_shot
  _partial_: true
