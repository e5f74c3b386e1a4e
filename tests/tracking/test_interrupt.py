"""Ctrl-C as a terminal sends it (SIGINT to the command's whole process group, workers included): the command
says ``interrupted`` in one line and exits 130, and every run it stopped ends KILLED, tagged as interrupted
(not FAILED as a fault, not "process died"), with what it had logged."""
from __future__ import annotations

import logging
import math
import os
import signal
import sqlite3
import subprocess
import sys
import time

import optuna
import pytest

from cg.errors import INTERRUPTED
from cg.sweep.__main__ import QuietAfterCtrlC
from cg.tracking.mlflow_run import STOPPED_TAG
from tests.cli import ROOT, User

FOREVER = ["train.epochs=10000000", "train.patience=10000000", "train.progress=false"]  # stopped long before


def interrupted(user: User, args: list[str], training: int) -> subprocess.CompletedProcess:
    """Run ``python -m cg.run ARGS``, press Ctrl-C once ``training`` runs train, return how it ended."""
    command = subprocess.Popen([sys.executable, "-m", "cg.run", *args], cwd=ROOT, env=user.env(), text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.time() + 300
        while _training(user) < training and time.time() < deadline:
            assert command.poll() is None, command.stderr.read()[-3000:]
            time.sleep(0.3)
        os.killpg(command.pid, signal.SIGINT)
        stdout, stderr = command.communicate(timeout=120)
    finally:  # a test that failed before its Ctrl-C leaves no command training forever
        if command.poll() is None:
            os.killpg(command.pid, signal.SIGKILL)
            command.wait()
    return subprocess.CompletedProcess(command.args, command.returncode, stdout, stderr)


def _training(user: User) -> int:
    """How many runs are RUNNING and past their first evaluation after epoch 0."""
    if not user.store.exists():
        return 0
    try:
        with sqlite3.connect(user.store) as connection:
            return connection.execute("select count(distinct r.run_uuid) from runs r join metrics m on m.run_uuid "
                                      "= r.run_uuid where r.status = 'RUNNING' and m.key = 'val_mAP' and m.step > 0"
                                      ).fetchone()[0]
    except sqlite3.OperationalError:  # MLflow is still making its tables
        return 0


def test_ctrl_c_on_a_parallel_multirun_ends_the_parent_and_every_job_killed(real_data, tmp_path):
    user = User(tmp_path)
    done = interrupted(user, ["-m", "seed=0,1", "hydra/launcher=parallel", *FOREVER], training=2)
    assert done.returncode == INTERRUPTED, done.stderr[-3000:]
    # one line of ours; Python's resource tracker may add its warning on the semaphores of the pool it killed
    assert done.stderr.splitlines()[0] == "interrupted" and "Traceback" not in done.stderr, done.stderr[-3000:]
    runs = user.runs()
    assert len(runs) == 3 and {r["status"] for r in runs} == {"KILLED"}  # the parent and both jobs, none FAILED
    assert all(user.tags(r["run_uuid"])[STOPPED_TAG] == "interrupted" for r in runs)
    (parent,) = [r for r in runs if user.tags(r["run_uuid"])["cg.role"] == "parent"]
    assert {user.tags(r["run_uuid"]).get("mlflow.parentRunId") for r in runs if r != parent} == {parent["run_uuid"]}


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
