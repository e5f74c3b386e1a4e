# @package _global_
# Ablation: the five contrastive losses (5 jobs).
#   python -m cg.run -m +ablation=loss [hydra/launcher=parallel] [seed=0,1,2]
hydra:
  sweeper:
    params:
      loss: clipgraphs,infonce,triplet,margin,npair
