# One node per object: the released CLIP text embedding of its name; rooms: of the room names
source:
  _target_: cg.features.sources.ReleasedText
  embeddings: ${arch.released_text}
groups: []  # groups these features read besides their own
