# Ours: learnable room nodes whose output is residual to CLIP: z = n(x) + a n(Â x) + offset[room], the 17
# offsets and a start at 0 (zero-shot CLIP); trained on the knowledge graph with loss= and sampling=.
# train.weight_decay pulls the rooms back to their CLIP text embeddings.
init: null
net:
  _target_: cg.model.encoders.RoomNodeEncoder
  in_dim: ${arch.dim}
  n_rooms: 17
  hops: 1
  init_mix: 0.0
