#!/usr/bin/env bash
# Build (or reuse) the environment, fetch and verify the data, run the main job, write reports/.
set -euo pipefail
source "$(dirname "$0")/env.sh"
cd "$(dirname "$0")/.."
python -m cg.data fetch
# Table I, GPT-3 (Table V) and Housekeep's matrices
python -m cg.run -m method=baseline \
  encoder=vit,rn50,convnext,roberta,glove,gpt3,housekeep_glove_cm,housekeep_roberta_cm,housekeep_zs_mlm
# unseen categories: zero-shot, CLIPGraphs as published, the no-graph ablation and our two variants, 5 seeds,
# two jobs at a time (one thread each)
python -m cg.run -m method=zero_shot arch=vit,rn50,convnext
python -m cg.run -m arch=vit,rn50,convnext model=gcn,mlp,gcn_residual seed=0,1,2,3,4 \
  hydra/launcher=parallel train.progress=false
python -m cg.run -m +experiment=ours_propagation arch=vit,rn50,convnext seed=0,1,2,3,4 \
  hydra/launcher=parallel train.progress=false
# Optuna: 30 trials over T and K (ViT-H text features, val mAP); --export writes conf/experiment/best_temperature_k.yaml
python -m cg.sweep sweeps/temperature_k.yaml --export
# ablations, one axis at a time at the paper setting, 3 seeds; then the full loss x edges x sampling x model grid
for axis in loss edges sampling model k temperature; do
  python -m cg.run -m +ablation="$axis" seed=0,1,2 hydra/launcher=parallel train.progress=false
done
python -m cg.run -m +ablation=full hydra/launcher=parallel train.progress=false
python -m cg.report --out reports
