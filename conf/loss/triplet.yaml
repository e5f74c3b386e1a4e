# Triplet loss on cosine similarity, averaged over the K negatives
temperature: 0.1
margin: 0.2
fn:
  _target_: cg.loss.triplet_loss
  _partial_: true
  margin: ${..margin}
