"""Optuna pieces built from a search-space file: the sampler, the pruner, the storage, and each suggestion."""
from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from typing import Any

import optuna
from optuna.distributions import BaseDistribution
from optuna.exceptions import ExperimentalWarning
from optuna.samplers import BaseSampler, RandomSampler, TPESampler
from optuna.storages import RDBStorage
from optuna.study import Study
from optuna.trial import FrozenTrial, Trial, TrialState
from sqlalchemy.exc import IntegrityError, ProgrammingError

from cg.sweep.spec import ParamSpec, SweepSpec
from cg.tracking.store import knock

SCHEMA_TRIES = 3  # creating the storage's tables, when other workers are creating them too


class TrialSeededSampler(BaseSampler):
    """The configured sampler, built afresh for each trial with seed ``seed + trial.number``.

    One seeded sampler per process would replay the same draws in every worker sharing a study and
    again after a resume; seeding by trial number keeps a one-worker study reproducible while every
    trial, whichever process runs it, draws differently.
    """

    def __init__(self, make: Callable[[int], BaseSampler], seed: int):
        self._make, self._seed = make, seed
        self._inner = make(seed)

    def before_trial(self, study: Study, trial: FrozenTrial) -> None:
        self._inner = self._make(self._seed + trial.number)
        self._inner.before_trial(study, trial)

    def infer_relative_search_space(self, study: Study, trial: FrozenTrial) -> dict[str, BaseDistribution]:
        return self._inner.infer_relative_search_space(study, trial)

    def sample_relative(self, study: Study, trial: FrozenTrial, search_space: dict[str, BaseDistribution]) -> dict[str, Any]:
        return self._inner.sample_relative(study, trial, search_space)

    def sample_independent(self, study: Study, trial: FrozenTrial, param_name: str,
                           param_distribution: BaseDistribution) -> Any:
        return self._inner.sample_independent(study, trial, param_name, param_distribution)

    def after_trial(self, study: Study, trial: FrozenTrial, state, values) -> None:
        self._inner.after_trial(study, trial, state, values)


def make_sampler(spec: SweepSpec) -> BaseSampler:
    options = dict(spec.sampler)
    name, seed = options.pop("name"), options.pop("seed", 0)
    if name == "random":
        return TrialSeededSampler(lambda s: RandomSampler(seed=s), seed)
    # constant_liar: a running trial counts as a bad result, so parallel workers spread out
    return TrialSeededSampler(lambda s: TPESampler(seed=s, constant_liar=True, **options), seed)


def make_pruner(spec: SweepSpec) -> optuna.pruners.BasePruner:
    options = dict(spec.pruner)
    if options.pop("name") == "none":
        return optuna.pruners.NopPruner()
    return optuna.pruners.MedianPruner(**options)


def make_storage(url: str, spec: SweepSpec, on_stale: Callable[[Study, FrozenTrial], None]) -> RDBStorage:
    """An RDB storage with heartbeats: a trial whose process died is failed after the grace period
    and handed to ``on_stale`` (which retries it)."""
    knock(url, "--storage")
    # several local workers may write to one sqlite file: wait for its lock instead of failing at once
    engine_kwargs = {"connect_args": {"timeout": 60}} if url.startswith("sqlite") else {}
    for attempt in range(SCHEMA_TRIES):
        try:
            return RDBStorage(url, engine_kwargs=engine_kwargs, heartbeat_interval=spec.heartbeat["interval"],
                              grace_period=spec.heartbeat["grace_period"], heartbeat_stale_trial_callback=on_stale)
        except (IntegrityError, ProgrammingError):
            # workers on other machines (no shared lock file) created Optuna's tables in a fresh database at
            # the same time: one transaction won ("duplicate key ... pg_type", "relation already exists"),
            # and the tables are there now
            if attempt == SCHEMA_TRIES - 1:
                raise
            time.sleep(1 + attempt)


def live_trials(study: Study) -> int:
    """How many of the study's trials run now, in any worker: first a trial whose heartbeat stopped (its process
    died) is failed, and handed to the storage's ``on_stale``."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExperimentalWarning)  # heartbeats are "experimental" since Optuna 2.9
        optuna.storages.fail_stale_trials(study)
    return len(study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)))


def suggest(trial: Trial, param: ParamSpec) -> Any:
    """The trial's value for ``param`` (named by its override key in the study)."""
    if param.type == "categorical":
        return trial.suggest_categorical(param.key, list(param.choices))
    if param.type == "int":
        return trial.suggest_int(param.key, param.low, param.high, step=param.step or 1, log=param.log)
    return trial.suggest_float(param.key, param.low, param.high, step=param.step, log=param.log)
