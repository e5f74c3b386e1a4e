# Ours: the released GCN widths, but the output is the CLIP embedding plus a learned correction
# (zero at the start), so the untrained model is exactly zero-shot CLIP
init: null
net:
  _target_: cg.model.encoders.GCNEncoder
  in_dim: ${arch.dim}
  hidden: [256, 128, 64]
  out_dim: ${arch.dim}
  dropout: 0.4
  negative_slope: 0.2
  residual: true
