# CLIPGraphs (paper section III): train a graph network on the knowledge graph, query test nodes alone
name: clipgraphs
prepare:
  _target_: cg.train.pipeline.prepare_clipgraphs
  _partial_: true
