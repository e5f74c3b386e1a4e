# The contrastive loss's temperature T and the number of negatives K (paper Sec. III), searched jointly
# for CLIPGraphs on the released ViT-H/14 text features, unseen-category protocol, selected on val mAP.
#   python -m cg.sweep sweeps/temperature_k.yaml [--n-trials N] [--storage URL]
# Trials are shortened (100 epochs, evaluating every 5) so 30 of them take minutes on a 2-core CPU;
# the median pruner stops a trial whose val mAP trails the median of earlier trials at the same epoch.
objective: best_val_mAP
direction: maximize
n_trials: 30
sampler: {name: tpe, seed: 0, n_startup_trials: 10}
pruner: {name: median, n_startup_trials: 5, n_warmup_steps: 20}
params:
  loss.temperature: {type: float, low: 0.01, high: 1.0, log: true}
  sampling.k: {type: int, low: 2, high: 64}
overrides:
  - method=clipgraphs
  - arch=vit
  - features=released_text
  - train.epochs=100
  - train.patience=6
  - train.progress=false
  - train.tsne=false
