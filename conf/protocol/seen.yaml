# Seen categories (the paper's Tables III-IV): each object's images split train:val:test = 15:5:10.
# Needs features=images.
split:
  _target_: cg.train.protocol.SeenImages
  ratio: [15, 5, 10]
  seed: ${seed}
  use_released_split: false
