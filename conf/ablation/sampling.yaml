# @package _global_
# Ablation: how (anchor, positive, K negatives) samples are drawn (3 jobs).
#   python -m cg.run -m +ablation=sampling [hydra/launcher=parallel] [seed=0,1,2]
hydra:
  sweeper:
    params:
      sampling: room_anchor,object_anchor,hard_negative
