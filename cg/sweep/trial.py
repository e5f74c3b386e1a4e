"""One trial: suggest values, compose the config, run it as a nested MLflow run, feed the pruner."""
from __future__ import annotations

import os
import socket
from dataclasses import dataclass
from pathlib import Path

import optuna
from optuna.trial import Trial, TrialState

from cg.errors import UserError
from cg.run import run
from cg.sweep.compose import compose_full, override, prepare_job
from cg.sweep.parent import Tracking
from cg.sweep.search import suggest
from cg.sweep.spec import PRUNE_METRIC, SweepSpec
from cg.tracking.mlflow_run import RunContext, RunStopped

COUNTED = (TrialState.COMPLETE, TrialState.PRUNED)  # what --n-trials counts


class SweepError(UserError, RuntimeError):
    """A study that cannot go on (its trials do not log the objective, every trial fails, ...): the search
    space or the overrides need changing, so the command says why in one line."""


class Pruned(RunStopped, optuna.TrialPruned):
    """The pruner stopped the trial: MLflow ends its run KILLED, Optuna marks it PRUNED."""


class Surplus(Exception):
    """Other workers already hold every trial the study still needs; this one is failed unrun."""


class TrialMetrics:
    """Listens to a trial's logged metrics: keeps the latest of each, reports val mAP to the pruner."""

    def __init__(self, trial: Trial):
        self.trial, self.latest = trial, {}

    def __call__(self, values: dict[str, float], step: int) -> None:
        self.latest.update(values)
        if PRUNE_METRIC in values:
            self.trial.report(values[PRUNE_METRIC], step)
            if self.trial.should_prune():
                raise Pruned(f"{PRUNE_METRIC} {values[PRUNE_METRIC]:.4f} at epoch {step}")


@dataclass(frozen=True)
class Objective:
    """What ``study.optimize`` calls for each trial."""

    spec: SweepSpec
    base: tuple[str, ...]  # the fixed overrides, then the command line's
    tracking: Tracking
    parent_run_id: str
    directory: Path
    n_trials: int

    def __call__(self, trial: Trial) -> float:
        self._check_surplus(trial)
        self.tracking.hold_parent(self.parent_run_id)
        trial.set_user_attr("sweep.worker", f"{socket.gethostname()}:{os.getpid()}")
        overrides = [*self.base, *(override(p.key, suggest(trial, p)) for p in self.spec.params)]
        cfg = prepare_job(compose_full(overrides), self.directory / "trials" / f"{trial.number:04d}", trial.number)
        name = trial.study.study_name
        tags = {"mlflow.parentRunId": self.parent_run_id, "cg.role": "trial", "mlflow.source.name": "cg.sweep",
                "sweep.study": name, "sweep.trial": str(trial.number)}
        metrics = TrialMetrics(trial)
        run(cfg, RunContext(tags, {"sweep.study": name, "sweep.trial": trial.number}, metrics, f"{name}#{trial.number}"))
        if self.spec.objective not in metrics.latest:
            raise SweepError(f"{self.spec.path}: objective: the run logged no {self.spec.objective} "
                             "(sweeps need a trained method, e.g. method=clipgraphs)")
        return metrics.latest[self.spec.objective]

    def _check_surplus(self, trial: Trial) -> None:
        # two workers can both see one trial missing and both ask: the lower trial number keeps its place
        held = trial.study.get_trials(deepcopy=False, states=(*COUNTED, TrialState.RUNNING))
        if sum(t.number < trial.number for t in held) >= self.n_trials:
            trial.set_user_attr("sweep.surplus", True)
            raise Surplus(f"trial {trial.number}: the study's {self.n_trials} trials are already taken")
