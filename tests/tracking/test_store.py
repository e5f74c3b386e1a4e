"""The store under several processes: a fresh sqlite file opened by many at once, and runs whose process died."""
from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import time

import pytest
from mlflow.tracking import MlflowClient

from cg.errors import UserError
from cg.tracking.liveness import FAILURE_TAG, PROCESS_TAG, process_tags, reap
from cg.tracking.store import knock, open_store, shown
from tests.cli import ROOT, User
from tests.conftest import new_store
from tests.services import free_port


def test_several_commands_on_a_fresh_sqlite_store_at_once(real_data, tmp_path):
    """Each creates MLflow's tables if it finds none; without the schema lock one of them dies with
    'duplicate column name' and its job is lost."""
    user = User(tmp_path)
    argv = [sys.executable, "-m", "cg.run", "method=baseline", "encoder=vit"]
    started = [subprocess.Popen(argv, cwd=ROOT, env=user.env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                text=True) for _ in range(4)]
    errors = [process.communicate(timeout=300)[1] for process in started]
    assert [p.returncode for p in started] == [0] * 4, "\n".join(errors)
    assert [r["status"] for r in user.runs()] == ["FINISHED"] * 4


def test_a_killed_run_is_failed_by_the_next_command_and_counted_by_the_report(real_data, tmp_path):
    user = User(tmp_path)
    forever = ["train.epochs=10000000", "train.patience=10000000", "train.progress=false"]  # killed long before
    training = subprocess.Popen([sys.executable, "-m", "cg.run", *forever],
                                cwd=ROOT, env=user.env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while not user.training() and time.time() < deadline:
        assert training.poll() is None, "the run ended before it could be killed"
        time.sleep(0.5)
    training.send_signal(signal.SIGKILL)
    training.wait(timeout=30)
    (run,) = user.runs()
    assert run["status"] == "RUNNING"  # what a SIGKILL leaves: nothing ran to end it

    user.run(f"python -m cg.report --out {tmp_path / 'reports'}")  # any command that opens the store
    (run,) = user.runs()
    assert run["status"] == "FAILED"
    assert user.tags(run["run_uuid"])[FAILURE_TAG].startswith(f"process {training.pid} died; found at ")
    page = (tmp_path / "reports" / "unseen.md").read_text()
    assert "Left out: 1 runs of the store that did not finish (1 process died)." in page


@pytest.fixture
def client_and_experiment(empty_store, tmp_path):
    return open_store(new_store(empty_store, tmp_path / "mlflow.db"), "clipgraphs")


def _running(client: MlflowClient, experiment: str, process: str) -> str:
    return client.create_run(experiment, tags={PROCESS_TAG: process}).info.run_id


def test_only_runs_whose_process_is_certainly_gone_are_ended(client_and_experiment):
    client, experiment = client_and_experiment
    host, boot, pid, start = process_tags()[PROCESS_TAG].split(" ")
    dead = subprocess.Popen(["true"])
    dead.wait()
    cases = {
        "alive (this process)": (" ".join([host, boot, pid, start]), "RUNNING"),
        "pid reused by another process": (" ".join([host, boot, pid, str(int(start) + 1)]), "FAILED"),
        "dead pid": (" ".join([host, boot, str(dead.pid), "1"]), "FAILED"),
        "another boot of this host": (" ".join([host, "another-boot", pid, start]), "FAILED"),
        "another host": (" ".join([socket.gethostname() + "-elsewhere", boot, str(dead.pid), "1"]), "RUNNING"),
        "no process tag": ("", "RUNNING"),
    }
    ids = {name: _running(client, experiment, process) for name, (process, _) in cases.items()}
    assert reap(client, experiment, by="a test") == 3
    for name, (_, status) in cases.items():
        run = client.get_run(ids[name])
        assert run.info.status == status, name
        assert (FAILURE_TAG in run.data.tags) == (status == "FAILED"), name
    assert os.getpid() == int(pid)


@pytest.mark.parametrize("uri, reason", [
    # the message of the one knock on the door; MLflow's own, minutes of retries later, reads otherwise
    ("http://127.0.0.1:{port}", "no store answers there (Connection refused)"),
    ("postgresql://cg@127.0.0.1:{port}/cg", "no store answers there ("),
    ("postgresql://cg:secret@127.0.0.1:{port}/cg", "no store answers there ("),
    ("sqlite+bogus:///{port}.db", "Can't load plugin: sqlalchemy.dialects:sqlite.bogus"),
    ("bogus://nowhere", "got unsupported URI 'bogus://nowhere'"),
])
def test_a_store_that_cannot_be_used_is_one_user_error_naming_it(uri, reason):
    uri = uri.format(port=free_port())
    with pytest.raises(UserError) as raised:
        open_store(uri, "clipgraphs")
    said = str(raised.value)
    assert said.startswith(f"tracking URI {uri.replace(':secret@', ':***@')}: ") and reason in said, said
    assert "secret" not in said  # a password stays out of terminals and logs


def test_shown_masks_every_password_of_a_command_line_and_nothing_else():
    line = "python -m cg.sweep s.yaml --storage postgresql://cg:pw@db:5432/o tracking.uri=http://a:b@h:5000/x@y"
    assert shown(line) == "python -m cg.sweep s.yaml --storage postgresql://cg:***@db:5432/o tracking.uri=http://a:***@h:5000/x@y"
    for plain in ("sqlite:////tmp/m.db", "postgresql://cg@db/o", "http://h:5000/path@x"):
        assert shown(plain) == plain


def test_a_sqlite_store_whose_folder_cannot_be_made_is_one_line(tmp_path):
    """sqlite makes no folders: ours are made (a store in a new folder just works), and one that cannot be is
    named, for a tracking URI and for a sweep's --storage alike."""
    (tmp_path / "file").write_text("")
    uri = f"sqlite:///{tmp_path / 'file' / 'under' / 'mlflow.db'}"
    for name in ("tracking URI", "--storage"):
        with pytest.raises(UserError, match=re.escape(f"{name} {uri}: cannot make its folder {tmp_path / 'file' / 'under'}")):
            knock(uri, name)
    with pytest.raises(UserError, match="cannot make its folder"):
        open_store(uri, "clipgraphs")
    fresh = tmp_path / "new" / "deeper" / "mlflow.db"
    open_store(f"sqlite:///{fresh}", "clipgraphs")
    assert fresh.is_file()
