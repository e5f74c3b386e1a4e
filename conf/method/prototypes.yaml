# Anchored room prototypes: a 17 x d table that starts at the CLIP room text embeddings, trained with
# cross-entropy over the rooms on the training objects plus pull * ||W - W0||^2 (full-batch Adam).
# selection= chooses pull and T among the candidates below (train and val objects only), then refits.
name: prototypes
groups: [arch, features, protocol, selection, labels, evaluate]  # what it reads
prepare:
  _target_: cg.train.adapt.prepare_adapter
  _partial_: true
adapter:
  _target_: cg.model.adapters.Prototypes
  steps: 300
  lr: 0.01  # the norm of one step of the whole table (a rotation-invariant Adam)
  bias: false  # also learn a free per-room offset (a room prior)
search:  # candidates, each a number or a list (a number fixes it); the first is the most zero-shot-like
  pull: [0.1, 0.01, 0.001]  # pull 1 and 0 were never chosen in CV on Housekeep's train and val objects
  temperature: [0.05, 0.02, 0.01]
