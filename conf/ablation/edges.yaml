# @package _global_
# Ablation: the edge types and weights of the knowledge graph (6 jobs).
#   python -m cg.run -m +ablation=edges [hydra/launcher=parallel] [seed=0,1,2]
hydra:
  sweeper:
    params:
      edges: paper,binary,no_same_room,no_wrong_room,uniform_same_room,abs_wrong_room
