"""hydra/sweeper=grid: Hydra's basic sweeper whose check before launching composes one config per swept value."""
from __future__ import annotations

import itertools
import os
import subprocess
import sys

from hydra.core.plugins import Plugins
from hydra.utils import get_class
from mlflow.tracking import MlflowClient

from tests.conftest import ROOT, compose_config

TARGET = "hydra_plugins.cg_sweeper.grid_sweeper.GridSweeper"


class _Loader:
    def __init__(self):
        self.composed: list[list[str]] = []

    def load_sweep_config(self, config, overrides):
        self.composed.append(list(overrides))


def test_the_check_composes_the_first_job_and_each_other_value_once() -> None:
    Plugins.instance()  # Hydra's plugin scan re-executes the plugin modules: take the class it registered
    sweeper = get_class(TARGET)(max_batch_size=None)
    sweeper.config, sweeper.hydra_context = None, type("Context", (), {"config_loader": _Loader()})()
    batch = [list(job) + ["+ablation=full"] for job in itertools.product(["loss=a", "loss=b"], ["model=x", "model=y", "model=z"])]
    sweeper.validate_batch_is_legal(batch)
    assert sweeper.hydra_context.config_loader.composed == [
        ["loss=a", "model=x", "+ablation=full"], ["loss=a", "model=y", "+ablation=full"],
        ["loss=a", "model=z", "+ablation=full"], ["loss=b", "model=x", "+ablation=full"]]


def test_it_is_the_default_sweeper(tmp_path) -> None:
    assert compose_config([], tmp_path).hydra.sweeper._target_ == TARGET


def test_a_bad_value_of_an_axis_fails_before_any_job_runs(tracking_uri, tmp_path) -> None:
    command = [sys.executable, "-m", "cg.run", "-m", "+ablation=loss", "loss=clipgraphs,no_such_loss", "model=gcn,mlp",
               "train.epochs=2", "train.progress=false", f"hydra.sweep.dir={tmp_path / 'multirun'}"]
    done = subprocess.run(command, cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True,
                          text=True, timeout=240)
    assert done.returncode != 0 and "no_such_loss" in done.stderr
    client = MlflowClient(tracking_uri)
    runs = client.search_runs([client.get_experiment_by_name("clipgraphs").experiment_id])
    assert [r.data.tags["cg.role"] for r in runs] == ["parent"]  # the multirun's parent run, no job
