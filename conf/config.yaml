# The paper's setting. Every ablation axis is a config group; override any of them on the command line:
#   python -m cg.run arch=rn50 loss=triplet edges=binary sampling.k=32 model=mlp
defaults:
  - _self_
  - paths: default
  - tracking: default
  - evaluate: default
  - method: clipgraphs
  - encoder: vit       # method=baseline: which fixed scores (Table I, GPT-3, Housekeep)
  - arch: vit          # CLIP backbone: vit | rn50 | convnext
  - features: released_text
  - protocol: unseen
  - selection: val    # how settings are chosen without the test objects: val | cv | cv_category
  - labels: released  # the training objects' rooms: released | housekeep_top | housekeep_soft | mixed
  - edges: paper
  - model: gcn
  - loss: clipgraphs
  - sampling: room_anchor
  - train: default
  - inference: nodes
  - extract: default
  - debug: null        # debug=fast: a few epochs in a scratch store (conf/debug/)
  - override hydra/sweeper: grid  # multiruns check each swept value before launching, not each job

seed: 0
images: null  # an IRONA-style image folder (<object>/<image>.<ext>), shared by extraction and features=images

hydra:
  run:
    dir: ${paths.output_dir}/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: ${paths.output_dir}/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
  job:
    chdir: false
  callbacks:
    parent_run:
      _target_: cg.tracking.callbacks.ParentRunCallback
