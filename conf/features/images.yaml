# One node per image from a feature store; images=DIR extracts (resumably) first.
# extract.store=PATH (or features.source.store=PATH) reads a given store, e.g. the imported released files.
source:
  _target_: cg.features.sources.ImageStoreFeatures
  store: ${extract.store}
groups: [extract]  # groups these features read besides their own
