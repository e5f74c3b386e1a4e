# CLIP ConvNeXt-B text embeddings of the object and room names (released files): cosine similarity (Table I)
name: convnext
source:
  _target_: cg.evaluate.baselines.TextEmbeddingScores
  embeddings: clip_convnext_base
