# @package _global_
# Ablation: every loss x edges x sampling x model combination (5 x 6 x 3 x 6 = 540 jobs).
#   python -m cg.run -m +ablation=full hydra/launcher=parallel   (or a SLURM launcher, see the README)
hydra:
  sweeper:
    params:
      loss: clipgraphs,infonce,triplet,margin,npair
      edges: paper,binary,no_same_room,no_wrong_room,uniform_same_room,abs_wrong_room
      sampling: room_anchor,object_anchor,hard_negative
      model: gcn,gat,sage,mlp,gcn_residual,propagation
train:
  tsne: false  # 540 t-SNE figures would cost more than a minute of the grid and nobody looks at them all
tracking:
  figures: false  # nor 540 confusion heatmaps: ~0.3 s a job (the counts stay, as each run's confusion table)
