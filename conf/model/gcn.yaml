# The released CLIPGraphs network: GCNConv d->256->128->64, dropout 0.4, LeakyReLU 0.2, Linear 64->128
init: null  # "released": start from the released model2.pth (gcn, arch=vit only)
net:
  _target_: cg.model.encoders.GCNEncoder
  in_dim: ${arch.dim}
  hidden: [256, 128, 64]
  out_dim: 128
  dropout: 0.4
  negative_slope: 0.2
