# @package _global_
# A quick check of a change: python -m cg.run debug=fast [...]. A few epochs, no t-SNE and no progress bar,
# in a scratch store of its own (outputs/debug/mlflow.db), so a debug run never reaches a report.
train:
  epochs: 5
  eval_every: 1
  tsne: false
  progress: false
tracking:
  uri: sqlite:///${paths.output_dir}/debug/mlflow.db
  experiment: debug
