#!/usr/bin/env bash
# The main job's unseen-category section (reports/unseen.md): every method, both selections, on Housekeep's
# object split (5 seeds) and in a nested cross-validation over all 269 objects (5 outer folds, fold seed 0,
# each method's selection inside). Two jobs at a time, one thread each. Run alone: bash scripts/unseen.sh
source "$(dirname "$0")/env.sh"
archs=vit,rn50,convnext
all=vit,rn50,convnext,ensemble_mean,ensemble_concat  # adapters also on the two backbone ensembles
seeds=seed=0,1,2,3,4
folds="protocol.split.folds=5 protocol.split.fold=0,1,2,3,4"
parallel="hydra/launcher=parallel train.progress=false train.tsne=false"
# zero-shot CLIP: no training, so one seed; on Housekeep's split and on each outer fold
python -m cg.run -m method=zero_shot arch=$all
python -m cg.run -m method=zero_shot arch=$all $folds
# adapters of CLIP: val selection (deterministic: one seed), cv selection (the seed moves the folds),
# the recommended recipe, Housekeep's annotations as labels
python -m cg.run -m method=prototypes,wise,cache arch=$all seed=0 $parallel
python -m cg.run -m method=wise,cache selection=cv arch=$all $seeds $parallel
python -m cg.run -m +experiment=ours_unseen arch=$all $seeds $parallel
python -m cg.run -m method=prototypes selection=cv labels=housekeep_top,housekeep_soft arch=$archs $seeds $parallel
# trained graphs: the published recipe, the no-graph ablation, our graph variants
python -m cg.run -m arch=$archs model=gcn,mlp,gcn_residual $seeds $parallel
python -m cg.run -m +experiment=ours_propagation arch=$archs $seeds $parallel
python -m cg.run -m +experiment=ours_room_nodes selection=val,cv arch=$archs $seeds $parallel
# nested cross-validation: the recommended recipe, the other cv-selected methods, the published recipe
python -m cg.run -m +experiment=ours_unseen arch=$all $folds $parallel
python -m cg.run -m method=wise,cache selection=cv arch=$all $folds $parallel
python -m cg.run -m +experiment=ours_room_nodes selection=cv arch=$archs $folds $parallel
python -m cg.run -m arch=$archs model=gcn $folds $parallel
