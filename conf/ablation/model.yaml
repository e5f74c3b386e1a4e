# @package _global_
# Ablation: the graph network, the no-graph MLP and our residual / propagation variants (6 jobs).
#   python -m cg.run -m +ablation=model [hydra/launcher=parallel] [seed=0,1,2]
hydra:
  sweeper:
    params:
      model: gcn,gat,sage,mlp,gcn_residual,propagation
