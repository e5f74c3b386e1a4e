# Fixed scores from a pretrained encoder or a published score file; choose the source with encoder=...
name: baseline
groups: [encoder, evaluate]  # the config groups it reads: logged as params, compared by reports
prepare:
  _target_: cg.evaluate.baselines.prepare_baseline
  _partial_: true
