# Tip-Adapter's training-free cache: zero-shot logits cos(x, W0) / T plus alpha times the training
# objects' labels weighted by exp(-beta (1 - cos(x, key))). selection= chooses alpha and beta.
name: cache
groups: [arch, features, protocol, selection, labels, evaluate]  # what it reads
prepare:
  _target_: cg.train.adapt.prepare_adapter
  _partial_: true
adapter:
  _target_: cg.model.adapters.Cache
search:
  alpha: [0.0, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0]
  beta: [1.0, 3.0, 5.5, 10.0, 20.0]
  temperature: 0.01
