# RoBERTa text embeddings of the object and room names (released files): cosine similarity (Table I)
name: roberta
source:
  _target_: cg.evaluate.baselines.TextEmbeddingScores
  embeddings: roberta
