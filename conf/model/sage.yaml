# GraphSAGE (mean aggregation) with the GCN's widths
init: null  # "released": start from the released model2.pth (gcn, arch=vit only)
net:
  _target_: cg.model.encoders.SAGEEncoder
  in_dim: ${arch.dim}
  hidden: [256, 128, 64]
  out_dim: 128
  dropout: 0.4
  negative_slope: 0.2
