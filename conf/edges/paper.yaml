# The paper's five edge types: (1) self 1, (2) same object 1, (3) same true room U(0.5, 0.7),
# (4) object -> true room: positive soft score, (5) object -> other rooms: negative soft score.
spec:
  self_edges: {enabled: true, weight: 1.0}
  same_object: {enabled: true, weight: 1.0}
  same_room: {enabled: true, mode: uniform_random, low: 0.5, high: 0.7, value: 0.6}
  correct_room: {enabled: true, binary: false}
  wrong_room: {enabled: true, binary: false}
# GCN normalisation cannot take the negative type-5 weights: clamp (to 0, as the released model) | abs | drop | error
negative_weights: clamp
add_self_loops: false  # the self edges above are explicit
min_agreement: null  # keep only (receptacle, object) annotations where this fraction of annotators agree
