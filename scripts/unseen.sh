#!/usr/bin/env bash
# The main job's unseen-category section (reports/unseen.md): every method and selection, on Housekeep's
# object split (5 seeds) and in a nested cross-validation over all 269 objects (5 outer folds, fold seed 0,
# each method's selection inside). Run alone: bash scripts/unseen.sh
# Two streams of jobs run side by side, one thread each (the jobs are small: a process per job, or joblib's
# workers per multirun, would cost more in imports than the jobs themselves).
source "$(dirname "$0")/env.sh"
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
archs=vit,rn50,convnext
all=vit,rn50,convnext,ensemble_mean,ensemble_concat  # zero-shot and prototypes also on the two ensembles
seeds=seed=0,1,2,3,4
folds="protocol.split.folds=5 protocol.split.fold=0,1,2,3,4"
quiet="train.progress=false train.tsne=false"
# no confusion heatmap PNG per run (~0.7 s each): the page draws its own from the counts every run still logs
lean=tracking.figures=false
# first alone: it creates the MLflow store if there is none (two streams migrating one new store would race)
python -m cg.run -m method=zero_shot arch=$all $lean
adapters() {  # zero-shot and the adapters of CLIP (Housekeep's labels too, alone and mixed with the released)
  python -m cg.run -m method=zero_shot arch=$all $folds $lean
  python -m cg.run -m method=prototypes,wise,cache arch=$all seed=0 $lean  # val selection: deterministic, one seed
  python -m cg.run -m +experiment=ours_unseen arch=$all $seeds $lean
  python -m cg.run -m +experiment=ours_unseen arch=$all $folds $lean
  python -m cg.run -m method=prototypes selection=cv arch=$archs $seeds $lean
  python -m cg.run -m method=prototypes selection=cv arch=$archs $folds $lean
  python -m cg.run -m method=wise,cache selection=cv arch=$archs $seeds $lean
  python -m cg.run -m method=wise,cache selection=cv arch=$archs $folds $lean
  python -m cg.run -m method=prototypes selection=cv labels=housekeep_top,housekeep_soft,mixed arch=$archs $seeds $lean
}
graphs() {  # trained graphs: the published recipe, the no-graph ablation, our graph variants; then the
  # recommended recipe's selection alone (here to even out the two streams)
  python -m cg.run -m arch=$archs model=gcn,mlp,gcn_residual $seeds $quiet $lean
  python -m cg.run -m arch=$archs model=gcn $folds $quiet $lean
  python -m cg.run -m +experiment=ours_propagation arch=$archs $seeds $quiet $lean
  python -m cg.run -m +experiment=ours_room_nodes selection=val,cv arch=$archs $seeds $quiet $lean
  python -m cg.run -m +experiment=ours_room_nodes selection=cv arch=$archs $folds $quiet $lean
  python -m cg.run -m method=prototypes selection=cv_category arch=$archs $seeds $lean
}
adapters & first=$!
graphs & second=$!
wait $first || failed=1
wait $second || failed=1
exit ${failed:-0}
