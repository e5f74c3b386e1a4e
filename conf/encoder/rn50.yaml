# CLIP RN50 text embeddings of the object and room names (released files): cosine similarity (Table I)
name: rn50
source:
  _target_: cg.evaluate.baselines.TextEmbeddingScores
  embeddings: clip_RN50
