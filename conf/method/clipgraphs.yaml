# CLIPGraphs (paper section III): train a graph network on the knowledge graph, query test nodes alone
name: clipgraphs
groups: [arch, features, protocol, selection, labels, edges, model, loss, sampling, train, inference, evaluate]  # the config groups it reads: logged as params, compared by reports
prepare:
  _target_: cg.train.pipeline.prepare_clipgraphs
  _partial_: true
