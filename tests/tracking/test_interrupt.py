"""Ctrl-C as a terminal sends it (SIGINT to the command's whole process group, workers included): the command
says ``interrupted`` in one line and exits 130, and every run it stopped ends KILLED, tagged as interrupted
(not FAILED as a fault, not "process died"). A single run's own ending is tested in ``test_mlflow_run.py``."""
from __future__ import annotations

import logging
import math
import os
import signal
import socket
import subprocess
import sys
import time

import optuna
import pytest

from cg.errors import INTERRUPTED, QuietAfterCtrlC
from cg.tracking.callbacks import ParentRunCallback
from cg.tracking.liveness import PROCESS_TAG, STOPPED_TAG
from cg.tracking.store import open_store
from tests.cli import ROOT, User
from tests.conftest import compose_config
from tests.sweep.conftest import TINY

FOREVER = ["train.epochs=10000000", "train.patience=10000000", "train.progress=false"]  # stopped long before


def interrupted(user: User, args: list[str], training: int, module: str = "cg.run") -> subprocess.CompletedProcess:
    """Run ``python -m MODULE ARGS``, press Ctrl-C once ``training`` runs train, return how it ended."""
    command = subprocess.Popen([sys.executable, "-m", module, *args], cwd=ROOT, env=user.env(), text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.time() + 300
        while user.training() < training and time.time() < deadline:
            assert command.poll() is None, command.stderr.read()[-3000:]
            time.sleep(0.3)
        os.killpg(command.pid, signal.SIGINT)
        stdout, stderr = command.communicate(timeout=120)
    finally:  # a test that failed before its Ctrl-C leaves no command training forever
        if command.poll() is None:
            os.killpg(command.pid, signal.SIGKILL)
            command.wait()
    return subprocess.CompletedProcess(command.args, command.returncode, stdout, stderr)


def test_ctrl_c_on_a_multirun_ends_the_parent_and_its_job_killed_in_one_line(real_data, tmp_path):
    user = User(tmp_path)
    done = interrupted(user, ["-m", "seed=0,1", *FOREVER], training=1)
    assert done.returncode == INTERRUPTED, done.stderr[-3000:]
    assert [line for line in done.stderr.splitlines() if line.strip()] == ["interrupted"]
    runs = user.runs()
    assert len(runs) == 2 and {r["status"] for r in runs} == {"KILLED"}  # the parent and the job it stopped
    assert all(user.tags(r["run_uuid"])[STOPPED_TAG] == "interrupted" for r in runs)
    (parent,) = [r for r in runs if user.tags(r["run_uuid"])["cg.role"] == "parent"]
    assert {user.tags(r["run_uuid"]).get("mlflow.parentRunId") for r in runs if r != parent} == {parent["run_uuid"]}


def test_ctrl_c_on_a_sweep_ends_its_parent_and_its_trial_killed(real_data, tmp_path):
    """A resume takes the parent back (tests/sweep/test_sweep_study.py)."""
    user, spec = User(tmp_path), tmp_path / "tiny.yaml"
    spec.write_text(TINY.format(n_trials=1))
    done = interrupted(user, [str(spec), "--dir", str(tmp_path / "study"), *FOREVER], training=1, module="cg.sweep")
    assert done.returncode == INTERRUPTED, done.stderr[-3000:]
    assert [line for line in done.stderr.splitlines() if line.strip()] == ["interrupted"]
    role = lambda run: user.tags(run["run_uuid"])["cg.role"]
    ended = {role(run): (run["status"], user.tags(run["run_uuid"]).get(STOPPED_TAG)) for run in user.runs()}
    assert ended == {"sweep": ("KILLED", "interrupted"), "trial": ("KILLED", "interrupted")}


LIBRARY_LOGS_THE_CTRL_C = """
import logging, sys
from cg.errors import reported
{setup}
pool = logging.getLogger("sqlalchemy.pool.impl.QueuePool")  # what SQLAlchemy logs a failed connection return on
with reported():
    try:
        raise ValueError("a connection lost before the Ctrl-C")
    except ValueError:
        pool.error("Exception during reset or similar", exc_info=True)
    try:
        raise KeyboardInterrupt  # SIGINT while the pool returns a connection: logged, then raised on
    except KeyboardInterrupt:
        pool.error("Exception during reset or similar", exc_info=True)
        raise
"""


@pytest.mark.parametrize("setup", ["", "logging.basicConfig(stream=sys.stderr)"], ids=["last resort", "root handler"])
def test_a_library_logging_the_ctrl_c_it_unwinds_through_prints_nothing_after_it(setup):
    """A Ctrl-C that lands while SQLAlchemy returns a connection to its pool (seen once in a sweep's Ctrl-C):
    its log record of the KeyboardInterrupt, traceback and all, never reaches stderr; an earlier error does."""
    done = subprocess.run([sys.executable, "-c", LIBRARY_LOGS_THE_CTRL_C.format(setup=setup)], cwd=ROOT,
                          env={"PATH": os.environ["PATH"], "PYTHONPATH": str(ROOT)}, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == INTERRUPTED, done.stderr
    lines = done.stderr.splitlines()
    assert lines[-1] == "interrupted" and "KeyboardInterrupt" not in done.stderr
    assert sum("Exception during reset or similar" in line for line in lines) == 1  # the ValueError's, still said
    assert "ValueError: a connection lost before the Ctrl-C" in done.stderr


class _Kept(logging.Handler):
    def __init__(self) -> None:
        super().__init__()
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(record.getMessage())


@pytest.mark.parametrize("quiet", [False, True])
def test_optuna_says_nothing_of_a_trial_ctrl_c_stopped_once_the_sweep_filters_it(quiet):
    """cg.sweep's filter on Optuna's logger: without it, Optuna logs the interrupted trial (with a traceback)."""
    logger, kept = logging.getLogger("optuna.study._optimize"), _Kept()
    logger.addHandler(kept)
    quieter = QuietAfterCtrlC()
    if quiet:
        logger.addFilter(quieter)
    study = optuna.create_study()
    study.optimize(lambda trial: math.log(-1), n_trials=1, catch=(ValueError,))  # a failure still said, with why
    try:
        with pytest.raises(KeyboardInterrupt):
            study.optimize(lambda trial: (_ for _ in ()).throw(KeyboardInterrupt), n_trials=1)
    finally:
        logger.removeHandler(kept)
        logger.removeFilter(quieter)
    assert [t.state.name for t in study.trials] == ["FAIL", "FAIL"]
    assert len([m for m in kept.messages if "Trial 0 failed" in m]) == 2
    assert len([m for m in kept.messages if "Trial 1 failed" in m]) == (0 if quiet else 2)


def test_jobs_whose_workers_died_with_the_ctrl_c_end_killed_not_reaped_as_dead(tracking_uri, tmp_path):
    """A parallel launcher's pool kills its workers when Ctrl-C reaches it, often before they end their own
    runs: the interrupted parent ends those KILLED, before the store's reaping would call them dead; a job
    that had finished, or that runs on another machine, keeps its status."""
    config = compose_config([], tmp_path)
    callback = ParentRunCallback()
    callback.on_jobs_checked(config)
    client, experiment = open_store(tracking_uri, "clipgraphs")
    host = socket.gethostname()
    dead_here, elsewhere, finished = (
        client.create_run(experiment, tags={"mlflow.parentRunId": callback.run_id, PROCESS_TAG: process}).info.run_id
        for process in (f"{host} boot 999999999 1", "another-host boot 1 1", f"{host} boot 999999999 1"))
    client.set_terminated(finished, "FINISHED")
    parent = callback.run_id
    callback.interrupted = True  # what its Ctrl-C handler records
    callback._end(config, early=True)  # as the command's exit does after the KeyboardInterrupt
    status = lambda run: (client.get_run(run).info.status, client.get_run(run).data.tags.get(STOPPED_TAG))
    assert status(parent) == status(dead_here) == ("KILLED", "interrupted")
    assert status(elsewhere) == ("RUNNING", None) and status(finished) == ("FINISHED", None)
