# Anchor a training object, positive its true room, K other rooms as negatives (K <= 16)
_target_: cg.sampling.ObjectAnchorSampler
_partial_: true
k: 10
batch_size: 64
