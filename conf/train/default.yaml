# Adam, full-graph steps, early stopping on val mAP
epochs: 300
lr: 0.001
weight_decay: 0.0005
eval_every: 5
patience: 10  # evaluations without a better val mAP before stopping
progress: true
tsne: true
deterministic: true  # torch's deterministic kernels (GAT's scatter softmax differs run to run without them)
precision: fp32  # bf16: the forward's products in bfloat16 on the CPU's matrix units, float32 weights (cg/train/precision.py)
