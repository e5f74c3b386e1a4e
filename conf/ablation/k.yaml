# @package _global_
# Ablation: K, the negatives per sample, with the paper's room-anchor sampler (6 jobs).
#   python -m cg.run -m +ablation=k [hydra/launcher=parallel] [seed=0,1,2]
hydra:
  sweeper:
    params:
      sampling.k: 2,5,10,20,40,64
