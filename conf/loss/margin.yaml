# Contrastive margin loss: (1 - sim+) + mean relu(sim- - margin)
temperature: 0.1
margin: 0.2
fn:
  _target_: cg.loss.margin_loss
  _partial_: true
  margin: ${..margin}
