"""Hyperparameter sweeps: an Optuna study over Hydra overrides, each trial a nested MLflow run.

``python -m cg.sweep sweeps/temperature_k.yaml [--n-trials N] [--storage URL] [overrides ...]``;
the search-space file format is in ``cg.sweep.spec``.
"""
from cg.sweep.spec import SweepSpec, SweepSpecError, load_spec
from cg.sweep.study import SweepOptions, SweepResult, run_study

__all__ = ["SweepOptions", "SweepResult", "SweepSpec", "SweepSpecError", "load_spec", "run_study"]
