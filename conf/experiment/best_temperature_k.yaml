# @package _global_
# Best trial 3 of sweep temperature_k (best_val_mAP 0.6229) from sweeps/temperature_k.yaml.
# Rerun: python -m cg.run +experiment=best_temperature_k
# Overrides: method=clipgraphs arch=vit features=released_text train.epochs=100 train.patience=6 train.progress=false train.tsne=false loss.temperature=0.12635598137381665 sampling.k=46
defaults:
- override /method: clipgraphs
- override /arch: vit
- override /features: released_text
train:
  epochs: 100
  patience: 6
  progress: false
  tsne: false
loss:
  temperature: 0.12635598137381665
sampling:
  k: 46
