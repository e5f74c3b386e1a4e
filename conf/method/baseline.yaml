# Fixed scores from a pretrained encoder or a published score file; choose the source with encoder=...
name: baseline
runner:
  _target_: cg.evaluate.baselines.run_baseline
  _partial_: true
