"""benchmarks/same_metrics.py as a user runs it: two real stores, the same jobs, equal or not."""
from __future__ import annotations

import os
import subprocess
import sys

from mlflow.tracking import MlflowClient

from tests.conftest import ROOT, new_store

SCRIPT = ROOT / "benchmarks" / "same_metrics.py"


def _store(empty_store, path, val_maps: list[float], also: tuple = ()) -> str:
    """A store with two job runs (model gcn, mlp) whose val_mAP histories are ``val_maps`` and its reverse, and
    the ``(model, history, params)`` runs of ``also``."""
    uri = new_store(empty_store, path)
    client = MlflowClient(uri)
    experiment = client.create_experiment("clipgraphs", artifact_location=str(path.parent / "artifacts"))
    for model, history, params in (("gcn", val_maps, {}), ("mlp", val_maps[::-1], {}), *also):
        run = client.create_run(experiment, tags={"cg.role": "job"})
        for key, value in {"model": model, "seed": "0", **params}.items():
            client.log_param(run.info.run_id, key, value)
        for step, value in enumerate(history):
            client.log_metric(run.info.run_id, "val_mAP", value, step=step)
        client.set_terminated(run.info.run_id)
    return uri


def _compare(first: str, second: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), first, second], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})


def test_equal_histories_pass_and_a_last_bit_fails(empty_store, tmp_path) -> None:
    a = _store(empty_store, tmp_path / "a" / "m.db", [0.25, 0.5])
    b = _store(empty_store, tmp_path / "b" / "m.db", [0.25, 0.5])
    c = _store(empty_store, tmp_path / "c" / "m.db", [0.25, 0.5000000000000001])
    same, differ = _compare(a, b), _compare(a, c)
    assert same.returncode == 0 and "2 jobs in both stores (2 and 2 in each); 2 identical, 0 differ" in same.stdout
    assert differ.returncode == 1 and "differs: model=gcn seed=0: val_mAP" in differ.stdout
    assert "differs: model=mlp seed=0: val_mAP" in differ.stdout
    # mlp's reversed histories end on the same value: only gcn's final value moved, by one ulp of 0.5
    assert "final val_mAP: 1 of 2 jobs differ, by at most 1.11e-16" in differ.stdout
    assert "final " not in same.stdout


def test_a_store_with_two_results_for_one_key_compares_neither(empty_store, tmp_path) -> None:
    """An ablation's run at another learning rate is another key; two results of one key (a param outside the
    key differs) cannot be matched: said, and left out, never compared with one picked at random."""
    lr = ("gcn", [0.1, 0.2], {"train.lr": "0.05"})  # another key: compared with its own
    twice = ("mlp", [0.9, 0.9], {"train.epochs": "2"})  # mlp seed=0 again, another result
    a = _store(empty_store, tmp_path / "a" / "m.db", [0.25, 0.5], also=(lr, twice))
    b = _store(empty_store, tmp_path / "b" / "m.db", [0.25, 0.5], also=(lr,))
    done = _compare(a, b)
    assert done.returncode == 0
    assert "ambiguous: model=mlp seed=0: 2 and 1 different results with these choices" in done.stdout
    assert "2 jobs in both stores (3 and 3 in each); 2 identical, 0 differ, 1 ambiguous" in done.stdout
