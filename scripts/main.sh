#!/usr/bin/env bash
# Build (or reuse) the environment, fetch and verify the data, run the main job, write reports/.
source "$(dirname "$0")/env.sh"
python -m cg.data fetch
python -m cg.run -m method=baseline \
  encoder=vit,rn50,convnext,roberta,glove,gpt3,housekeep_glove_cm,housekeep_roberta_cm,housekeep_zs_mlm
python -m cg.report --out reports
