# Hydra's basic sweeper with a check of each swept value instead of every job (hydra_plugins/cg_sweeper)
defaults:
  - basic
  - _self_
_target_: hydra_plugins.cg_sweeper.grid_sweeper.GridSweeper
