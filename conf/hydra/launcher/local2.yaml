# Two jobs at a time in loky worker processes (hydra-joblib-launcher). joblib gives each worker
# cpu_count() // n_jobs threads (OMP_NUM_THREADS & co.), so the jobs do not oversubscribe the cores.
defaults:
  - joblib
  - _self_
n_jobs: 2
