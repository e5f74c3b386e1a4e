"""A tiny search space (a few epochs, temperatures up to 50 so the median pruner has something to
prune) and helpers to read a study and its MLflow runs back."""
from __future__ import annotations

import os
import sqlite3
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest
from mlflow.tracking import MlflowClient

from cg.sweep.study import SweepOptions
from tests.conftest import ROOT

TINY = """\
objective: best_val_mAP
n_trials: {n_trials}
sampler: {{name: random, seed: 0}}
pruner: {{name: median, n_startup_trials: 1, n_warmup_steps: 0}}
heartbeat: {{interval: 1, grace_period: 6}}  # a loaded machine delays beats by seconds
params:
  loss.temperature: {{type: float, low: 0.01, high: 50.0, log: true}}
  sampling.k: {{type: int, low: 1, high: 16}}
overrides: [train.epochs=6, train.eval_every=2, train.patience=100, train.progress=false, train.tsne=false]
"""


@pytest.fixture
def tiny_spec(tmp_path) -> Path:
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY.format(n_trials=4))
    return path


@pytest.fixture
def options(tmp_path) -> SweepOptions:
    """The study folder inside tmp_path (its best config goes there too, never into the project's conf/)."""
    return SweepOptions(directory=tmp_path / "study")


def start_worker(spec: Path, options: SweepOptions, n_trials: int) -> subprocess.Popen:
    """``python -m cg.sweep`` in another process, on the same study (env: the test's data and MLflow store)."""
    command = [sys.executable, "-m", "cg.sweep", str(spec), "--n-trials", str(n_trials),
               "--dir", str(options.directory)]
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    return subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def trial_states(directory: Path) -> list[tuple[int, str, int]]:
    """(number, state, intermediate values) of each trial, read with plain sqlite: opening an Optuna
    storage here would create its tables, racing the worker that is creating them."""
    db = directory / "optuna.db"
    if not db.exists():
        return []
    try:
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=10) as connection:
            return connection.execute(
                "select t.number, t.state, count(v.trial_intermediate_value_id) from trials t "
                "left join trial_intermediate_values v on v.trial_id = t.trial_id group by t.trial_id").fetchall()
    except sqlite3.OperationalError:  # no tables yet
        return []


def wait_for(condition, process: subprocess.Popen, timeout: float = 120) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if process.poll() is not None:
            raise AssertionError(f"the worker exited early:\n{process.stdout.read()}")
        if time.monotonic() > deadline:
            process.kill()
            raise TimeoutError("the worker did not get there in time")
        time.sleep(0.05)


def sweep_runs(tracking_uri: str, study: str) -> tuple[list, list]:
    """The study's MLflow parent runs and trial runs (from this store: mlflow's global URI may be another test's)."""
    client = MlflowClient(tracking_uri)
    experiment = client.get_experiment_by_name("clipgraphs").experiment_id
    runs = client.search_runs([experiment], filter_string=f"tags.`sweep.study` = '{study}'")
    parents = [r for r in runs if r.data.tags["cg.role"] == "sweep"]
    return parents, [r for r in runs if r.data.tags["cg.role"] == "trial"]


def counted_runs(trials: list) -> Counter:
    """How often each trial number has an MLflow run that ended FINISHED or KILLED (pruned)."""
    return Counter(int(r.data.tags["sweep.trial"]) for r in trials if r.info.status in ("FINISHED", "KILLED"))
