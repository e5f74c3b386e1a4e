# CLIPGraphs (paper section III): train a graph network on the knowledge graph, query test nodes alone
name: clipgraphs
runner:
  _target_: cg.train.pipeline.run_clipgraphs
  _partial_: true
