# Local parallel jobs: python -m cg.run -m +ablation=loss hydra/launcher=parallel [hydra.launcher.n_jobs=N]
# Jobs run in joblib's loky worker processes, started after the multirun's MLflow parent run exists (they
# inherit CG_PARENT_RUN_ID). joblib caps each worker at cpu_count() // n_jobs threads (OMP_NUM_THREADS,
# MKL_NUM_THREADS, ... unless already set), so two jobs on two cores run one thread each (tag cg.threads).
defaults:
  - joblib
  - _self_
n_jobs: 2
