"""hydra/sweeper=grid: Hydra's basic sweeper whose check before launching composes one config per swept value."""
from __future__ import annotations

import itertools
import os
import re
import subprocess
import sys

import pytest
from hydra.core.plugins import Plugins
from hydra.utils import get_class

from cg.config import ConfigError, compose
from tests.conftest import ROOT, compose_config

TARGET = "hydra_plugins.cg_sweeper.grid_sweeper.GridSweeper"


class _Loader:
    """Hydra's config loader as the sweeper uses it: composes each job's config (for real), and records which."""

    def __init__(self):
        self.composed: list[list[str]] = []

    def load_sweep_config(self, config, overrides):
        self.composed.append(list(overrides))
        return compose(list(overrides), with_hydra=True)


def _sweeper():
    Plugins.instance()  # Hydra's plugin scan re-executes the plugin modules: take the class it registered
    sweeper = get_class(TARGET)(max_batch_size=None)
    sweeper.config, sweeper.hydra_context = None, type("Context", (), {"config_loader": _Loader()})()
    return sweeper


def test_the_check_composes_the_first_job_and_each_other_value_once() -> None:
    sweeper = _sweeper()
    jobs = [[*job, "+ablation=loss"] for job in itertools.product(["loss=clipgraphs", "loss=triplet"],
                                                                 ["model=gcn", "model=mlp", "model=sage"])]
    sweeper.check_jobs(jobs)
    assert sweeper.hydra_context.config_loader.composed == [
        ["loss=clipgraphs", "model=gcn", "+ablation=loss"], ["loss=clipgraphs", "model=mlp", "+ablation=loss"],
        ["loss=clipgraphs", "model=sage", "+ablation=loss"], ["loss=triplet", "model=gcn", "+ablation=loss"]]


@pytest.mark.parametrize("jobs, message", [
    ([["sampling.k=-1", "model=gcn"], ["sampling.k=5", "model=gcn"]], "sampling.k=-1: expected a finite value > 0"),
    ([["sampling.k=5", "model=gcn"], ["sampling.k=5", "model=mlp"], ["sampling.k=0", "model=gcn"]],
     "sampling.k=0: expected a finite value > 0"),  # the first job's value of model, the bad one of sampling.k
    ([["model.net.in_dim=1024", "model=gcn"], ["model.net.in_dim=7", "model=gcn"]],
     "model.net.in_dim=7: expected arch.dim=1024, the features' width"),  # only building the network refuses it
    ([["model.net.in_dim=7", "sampling.k=5"], ["model.net.in_dim=7", "sampling.k=-1"]],
     "sampling.k=-1: expected a finite value > 0"),  # every job's schema before the first job's classes
], ids=["first job", "a later value", "a later value only a build refuses", "the schema of every job first"])
def test_the_check_runs_the_schema_on_each_composed_config(jobs, message) -> None:
    with pytest.raises(ConfigError) as caught:
        _sweeper().check_jobs(jobs)
    bad = next(job for job in jobs if message.split(":")[0] in job)
    assert str(caught.value) == f"{message} (in the multirun job {' '.join(bad)})"


def test_it_is_the_default_sweeper(tmp_path) -> None:
    assert compose_config([], tmp_path).hydra.sweeper._target_ == TARGET


def test_a_bad_value_of_an_axis_fails_before_any_job_runs(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path / 'mlflow.db'}")  # none yet: none may appear
    command = [sys.executable, "-m", "cg.run", "-m", "+ablation=loss", "loss=clipgraphs,no_such_loss", "model=gcn,mlp",
               "train.epochs=2", "train.progress=false", f"hydra.sweep.dir={tmp_path / 'multirun'}"]
    done = subprocess.run(command, cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True,
                          text=True, timeout=240)
    assert done.returncode != 0 and "no_such_loss" in done.stderr
    assert not (tmp_path / "mlflow.db").exists()  # no job ran, and no parent run was opened either


@pytest.mark.parametrize("setting, message", [
    ("hydra.launcher.n_jobs=0", "hydra.launcher.n_jobs=0: expected an integer >= 1"),
    ("hydra.sweeper.max_batch_size=0", "hydra.sweeper.max_batch_size=0: expected null or an integer >= 1"),
])
def test_a_launcher_or_sweeper_setting_that_cannot_work_is_refused_first(setting, message):
    """joblib and submitit refuse these only after the parent run exists, in a traceback; ``sweep`` checks them
    before the jobs (whose refusal before the parent run the subprocess test above shows)."""
    config = compose(["hydra/launcher=parallel", setting], with_hydra=True)
    sweeper = _sweeper()
    sweeper.config, sweeper.max_batch_size = config, config.hydra.sweeper.max_batch_size
    with pytest.raises(ConfigError, match=re.escape(message)):
        sweeper.check_settings()
