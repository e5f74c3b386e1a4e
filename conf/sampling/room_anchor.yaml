# The paper's: anchor a room, positive a training object in it, K negatives from outside it;
# batch_size samples (the paper's M) are averaged per step
_target_: cg.sampling.RoomAnchorSampler
_partial_: true
k: 10
batch_size: 64
