#!/usr/bin/env bash
# Build (or reuse) the environment, fetch and verify the data, run the main job, write reports/.
set -euo pipefail
source "$(dirname "$0")/env.sh"
cd "$(dirname "$0")/.."
python -m cg.data fetch
# Table I, GPT-3 (Table V) and Housekeep's matrices
python -m cg.run -m method=baseline \
  encoder=vit,rn50,convnext,roberta,glove,gpt3,housekeep_glove_cm,housekeep_roberta_cm,housekeep_zs_mlm
# unseen categories: every method, both selections, Housekeep's split (5 seeds) and a nested cross-validation
bash "$(dirname "$0")/unseen.sh"
# Optuna: 30 trials over T and K (ViT-H text features, val mAP); --export writes conf/experiment/best_temperature_k.yaml
python -m cg.sweep sweeps/temperature_k.yaml --export
# ablations, one axis at a time at the paper setting, 3 seeds; then the full loss x edges x sampling x model grid
for axis in loss edges sampling model k temperature; do
  python -m cg.run -m +ablation="$axis" seed=0,1,2 hydra/launcher=parallel train.progress=false
done
python -m cg.run -m +ablation=full hydra/launcher=parallel train.progress=false
python -m cg.report --out reports
