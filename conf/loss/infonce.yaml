# InfoNCE: the positive is in the denominator
temperature: 0.1
margin: 0.2
fn:
  _target_: cg.loss.infonce_loss
  _partial_: true
  temperature: ${..temperature}
