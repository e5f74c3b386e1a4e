"""Hyperparameter sweeps: an Optuna study over Hydra overrides, each trial a nested MLflow run.

``python -m cg.sweep sweeps/temperature_k.yaml [--n-trials N] [--storage URL] [overrides ...]``;
the search-space file format is in ``cg.sweep.spec``, the study in ``cg.sweep.study``. The package imports
nothing itself: the report reads a sweep's names from ``cg.sweep.spec`` without the trials' torch.
"""
