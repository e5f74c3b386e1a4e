"""Sweep workers as on separate machines: each its own folder (``--dir``), data cache and outputs, sharing
only a PostgreSQL study (``--storage``) and a tracking server (``MLFLOW_TRACKING_URI``)."""
from __future__ import annotations

import re
import signal
import subprocess
import sys
import threading
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import optuna
import psycopg
import pytest
from mlflow.entities import ViewType
from mlflow.tracking import MlflowClient
from optuna.storages import RDBStorage
from optuna.trial import TrialState

from cg.sweep.spec import load_spec
from cg.sweep.parent import PARENT_ATTR, Tracking
from cg.sweep.search import make_storage
from cg.tracking.store import open_store
from tests.cli import ROOT, User
from tests.sweep.conftest import TINY

COUNTED = (TrialState.COMPLETE, TrialState.PRUNED)


def spec_file(tmp_path: Path, n_trials: int) -> Path:
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY.format(n_trials=n_trials))
    return path


def start_worker(machine: Path, spec: Path, storage: str, server: str, experiment: str, *overrides: str):
    """``python -m cg.sweep`` as a user on ``machine`` starts it (one thread: two workers share two cores)."""
    env = {**User(machine).env(), "MLFLOW_TRACKING_URI": server, "OMP_NUM_THREADS": "1"}
    argv = [sys.executable, "-m", "cg.sweep", str(spec), "--storage", storage, "--dir", str(machine / "study"),
            f"tracking.experiment={experiment}", *overrides]
    return subprocess.Popen(argv, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def finish(worker: subprocess.Popen) -> str:
    out, _ = worker.communicate(timeout=900)
    assert worker.returncode == 0, out[-4000:]
    return out


def study_runs(server: str, experiment: str) -> tuple[list, list]:
    """The experiment's active sweep parent runs and trial runs, read through the server."""
    client = MlflowClient(server)
    runs = client.search_runs([client.get_experiment_by_name(experiment).experiment_id], max_results=1000)
    return ([r for r in runs if r.data.tags["cg.role"] == "sweep"], [r for r in runs if r.data.tags["cg.role"] == "trial"])


def check_study(storage: str, server: str, experiment: str, n_trials: int) -> list:
    """Exactly ``n_trials`` counted trials, each with one counted MLflow run, all under one parent; returns
    the trials."""
    trials = optuna.load_study(study_name="tiny", storage=storage).trials
    counted = [t for t in trials if t.state in COUNTED]
    assert len(counted) == n_trials
    parents, runs = study_runs(server, experiment)
    assert len(parents) == 1 and {r.data.tags["mlflow.parentRunId"] for r in runs} == {parents[0].info.run_id}
    assert parents[0].info.status == "FINISHED" and "cg.failure" not in parents[0].data.tags  # even if a worker died
    finished = Counter(int(r.data.tags["sweep.trial"]) for r in runs if r.info.status in ("FINISHED", "KILLED"))
    assert finished == Counter(t.number for t in counted)  # no trial run twice, none lost
    return trials


def parent_line(out: str) -> str:
    return re.search(r"MLflow parent run (\w+)", out).group(1)


def test_two_workers_on_two_machines_finish_one_study_under_one_parent(pg, pg_server, tmp_path):
    storage, spec = pg.create_database("two_workers"), spec_file(tmp_path, 4)
    workers = [start_worker(tmp_path / f"machine{i}", spec, storage, pg_server, "two_workers") for i in (0, 1)]
    outputs = [finish(worker) for worker in workers]

    trials = check_study(storage, pg_server, "two_workers", 4)
    assert all(t.user_attrs.get("sweep.surplus") for t in trials if t.state not in COUNTED)
    assert len({t.user_attrs["sweep.worker"] for t in trials if t.state in COUNTED}) == 2  # both worked
    (parent,), _ = study_runs(pg_server, "two_workers")
    assert [parent_line(out) for out in outputs] == [parent.info.run_id] * 2  # the loser adopted the winner's
    assert parent.info.status == "FINISHED"


def test_a_worker_killed_mid_trial_has_its_trial_failed_by_the_heartbeat_and_retried(pg, pg_server, tmp_path):
    storage, spec = pg.create_database("killed_worker"), spec_file(tmp_path, 4)
    longer = ["train.epochs=40", "train.eval_every=2"]  # trials long enough to be caught training
    victim = start_worker(tmp_path / "machine0", spec, storage, pg_server, "killed_worker", *longer)
    other = start_worker(tmp_path / "machine1", spec, storage, pg_server, "killed_worker", *longer)
    number = _wait_for_training(storage, victim)
    victim.send_signal(signal.SIGKILL)
    victim.wait(timeout=30)
    finish(other)

    trials = check_study(storage, pg_server, "killed_worker", 4)
    assert trials[number].state == TrialState.FAIL
    (retry,) = [t for t in trials if t.system_attrs.get("failed_trial") == number]
    assert retry.params == trials[number].params and retry.state in COUNTED
    _, runs = study_runs(pg_server, "killed_worker")
    assert {r.info.status for r in runs if r.data.tags["sweep.trial"] == str(number)} == {"FAILED"}


def _wait_for_training(storage: str, worker: subprocess.Popen, timeout: float = 600) -> int:
    """The number of a trial that ``worker`` runs and that has reported a val mAP after epoch 0."""
    query = """select t.number from trials t join trial_user_attributes a on a.trial_id = t.trial_id
               where t.state = 'RUNNING' and a.key = 'sweep.worker' and a.value_json like %s
               and (select count(*) from trial_intermediate_values v where v.trial_id = t.trial_id) >= 2"""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert worker.poll() is None, worker.stdout.read()
        try:
            with psycopg.connect(storage) as connection:
                found = connection.execute(query, (f'%:{worker.pid}"',)).fetchall()
        except psycopg.errors.UndefinedTable:  # the worker has not created the study yet
            found = []
        if found:
            return found[0][0]
        time.sleep(0.1)
    worker.kill()
    raise TimeoutError("the worker was not seen training")


class _Racing(MlflowClient):
    """A client whose workers all wait after creating their candidate parent: each has looked for a
    recorded parent and found none before any records its own, as on machines that start together."""

    def __init__(self, uri: str, barrier: threading.Barrier):
        super().__init__(uri)
        self.barrier = barrier

    def create_run(self, *args, **kwargs):
        run = super().create_run(*args, **kwargs)
        self.barrier.wait(timeout=60)
        return run


@pytest.mark.parametrize("backend", ["sqlite", "postgresql"])
def test_workers_that_all_find_no_parent_end_up_with_one(backend, request, tmp_path):
    storage = (request.getfixturevalue("pg").create_database("racing") if backend == "postgresql"
               else f"sqlite:///{tmp_path / 'optuna.db'}")
    store, spec = f"sqlite:///{tmp_path / 'mlflow.db'}", load_spec(spec_file(tmp_path, 4))
    optuna.create_study(study_name="tiny", storage=storage)
    _, experiment = open_store(store, "racing")

    def race(workers: int) -> list[str]:
        barrier = threading.Barrier(workers)

        def worker(_) -> str:
            rdb = RDBStorage(storage)  # a connection of its own, as another machine has
            study = optuna.load_study(study_name="tiny", storage=rdb)
            tracking = Tracking(_Racing(store, barrier), experiment)
            return tracking.parent_run(study, rdb, spec, "python -m cg.sweep", spec.overrides)

        with ThreadPoolExecutor(workers) as pool:
            return list(pool.map(worker, range(workers)))

    client = MlflowClient(store)
    chosen = race(3)
    assert len(set(chosen)) == 1
    active = client.search_runs([experiment], "tags.`sweep.study` = 'tiny'")
    assert [r.info.run_id for r in active] == chosen[:1]
    assert "sweep.yaml" in {f.path for f in client.list_artifacts(chosen[0])}
    assert len(client.search_runs([experiment], run_view_type=ViewType.DELETED_ONLY)) == 2  # the losers' candidates

    # a parent recorded in the study but gone from the store is replaced once, whoever races to replace it
    client.delete_run(chosen[0])
    again = race(2)
    assert len(set(again)) == 1 and again[0] != chosen[0]
    assert optuna.load_study(study_name="tiny", storage=storage).user_attrs[PARENT_ATTR] == again[0]


def test_workers_opening_a_fresh_postgres_study_at_once_all_open_it(pg, tmp_path):
    """Their first connections all create Optuna's tables; one transaction wins and the others retry."""
    url, spec, barrier = pg.create_database("fresh"), load_spec(spec_file(tmp_path, 4)), threading.Barrier(4)

    def open_it(_) -> int:
        barrier.wait(timeout=60)
        return len(make_storage(url, spec, lambda study, trial: None).get_all_studies())

    with ThreadPoolExecutor(4) as pool:
        assert list(pool.map(open_it, range(4))) == [0] * 4
