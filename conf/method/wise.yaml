# WiSE-FT (weight-space ensembling): the room table fine-tuned from the CLIP room embeddings without a
# pull, then interpolated back, W0 + alpha (W - W0). selection= chooses alpha and T, then refits.
name: wise
groups: [arch, features, protocol, selection, labels, evaluate]  # what it reads
prepare:
  _target_: cg.train.adapt.prepare_adapter
  _partial_: true
adapter:
  _target_: cg.model.adapters.Wise
  steps: 300
  lr: 0.01  # the norm of one step of the whole table (a rotation-invariant Adam)
  bias: false
search:
  alpha: [0.0, 0.1, 0.25, 0.5, 0.75, 1.0]
  temperature: [0.05, 0.02, 0.01]
