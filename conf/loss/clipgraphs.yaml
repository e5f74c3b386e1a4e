# The paper's Eq. 1: exp(-w)-weighted, negatives-only denominator, temperature T
temperature: 0.1
margin: 0.2
fn:
  _target_: cg.loss.clipgraphs_loss
  _partial_: true
  temperature: ${..temperature}
