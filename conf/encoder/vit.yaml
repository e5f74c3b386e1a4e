# CLIP ViT-H/14 text embeddings of the object and room names (released files): cosine similarity (Table I)
name: vit
source:
  _target_: cg.evaluate.baselines.TextEmbeddingScores
  embeddings: clip_ViT-H_14
