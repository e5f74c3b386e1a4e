# Multi-class N-pair loss (Sohn 2016) on normalised embeddings / T
temperature: 0.1
margin: 0.2
fn:
  _target_: cg.loss.npair_loss
  _partial_: true
  temperature: ${..temperature}
