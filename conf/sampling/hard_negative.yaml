# Like room_anchor, but the K negatives are the most similar outside-room nodes of a random pool
_target_: cg.sampling.HardNegativeSampler
_partial_: true
k: 10
batch_size: 64
pool: 50
