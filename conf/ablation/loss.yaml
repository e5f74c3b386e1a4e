# @package _global_
# Ablation: the five contrastive losses. python -m cg.run -m +ablation=loss [hydra/launcher=local2]
hydra:
  sweeper:
    params:
      loss: clipgraphs,infonce,triplet,margin,npair
