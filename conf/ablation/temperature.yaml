# @package _global_
# Ablation: the loss temperature T (7 jobs); cg.sweep searches it jointly with K.
#   python -m cg.run -m +ablation=temperature [hydra/launcher=parallel] [seed=0,1,2]
hydra:
  sweeper:
    params:
      loss.temperature: 0.01,0.03,0.05,0.1,0.2,0.5,1.0
