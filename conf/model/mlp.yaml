# No graph: the same widths as plain linear layers (does the graph matter?)
init: null  # "released": start from the released model2.pth (gcn, arch=vit only)
net:
  _target_: cg.model.encoders.MLPEncoder
  in_dim: ${arch.dim}
  hidden: [256, 128, 64]
  out_dim: 128
  dropout: 0.4
  negative_slope: 0.2
