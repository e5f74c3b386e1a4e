# @package _global_
# Ablation: every loss x edges x sampling x model combination (5 x 6 x 3 x 6 = 540 jobs; hours on a laptop).
#   python -m cg.run -m +ablation=full hydra/launcher=parallel   (or a SLURM launcher, see the README)
hydra:
  sweeper:
    params:
      loss: clipgraphs,infonce,triplet,margin,npair
      edges: paper,binary,no_same_room,no_wrong_room,uniform_same_room,abs_wrong_room
      sampling: room_anchor,object_anchor,hard_negative
      model: gcn,gat,sage,mlp,gcn_residual,propagation
