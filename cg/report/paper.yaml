# The paper's published numbers (CLIPGraphs, Tables I-V): the only hand-typed values in any report.
# metric keys match our MLflow metrics without the "test_" prefix.
table1:  # language baselines: cosine similarity of object and room name embeddings
  convnext: {mAP: 0.405, hit1: 0.223, hit3: 0.472, hit5: 0.632}
  vit: {mAP: 0.456, hit1: 0.256, hit3: 0.576, hit5: 0.710}
  rn50: {mAP: 0.453, hit1: 0.275, hit3: 0.546, hit5: 0.643}
  roberta: {mAP: 0.417, hit1: 0.238, hit3: 0.491, hit5: 0.636}
  glove: {mAP: 0.148, hit1: 0.123, hit3: 0.208, hit5: 0.278}
table2:  # untuned CLIP: image embeddings vs room text embeddings
  convnext: {mAP: 0.41, hit1: 0.24, hit3: 0.46, hit5: 0.62}
  vit: {mAP: 0.42, hit1: 0.25, hit3: 0.49, hit5: 0.65}
  rn50: {mAP: 0.39, hit1: 0.19, hit3: 0.45, hit5: 0.67}
table3:  # CLIPGraphs: GCN on image nodes
  convnext: {mAP: 0.73, hit1: 0.62, hit3: 0.81, hit5: 0.88}
  vit: {mAP: 0.85, hit1: 0.76, hit3: 0.93, hit5: 0.97}
  rn50: {mAP: 0.66, hit1: 0.53, hit3: 0.75, hit5: 0.81}
table4:  # CLIPGraphs trained on images, queried with the objects' text embeddings
  convnext: {mAP: 0.64, hit1: 0.53, hit3: 0.69, hit5: 0.76}
  vit: {mAP: 0.77, hit1: 0.68, hit3: 0.77, hit5: 0.83}
  rn50: {mAP: 0.59, hit1: 0.46, hit3: 0.63, hit5: 0.74}
table5:  # final comparison
  clipgraphs: {mAP: 0.85, hit1: 0.76, hit3: 0.93, hit5: 0.97}
  gpt3: {mAP: 0.66, hit1: 0.52, hit3: 0.76, hit5: 0.81}
  best_language_encoder: {mAP: 0.456, hit1: 0.275, hit3: 0.576, hit5: 0.71}
