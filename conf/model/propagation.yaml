# Ours: CLIP embedding plus a learned amount of graph propagation (rooms take on their objects' features);
# starts at zero-shot CLIP, one parameter, so it cannot overfit 110 training objects
init: null
net:
  _target_: cg.model.encoders.PropagationEncoder
  in_dim: ${arch.dim}
  hops: 1
  init_mix: 0.0
