"""The MLflow store: one place that connects, creates the experiment, and makes sqlite safe for several writers.

Several processes write to one store when a multirun uses the parallel launcher or a sweep has several
workers. sqlite serialises writers with a file lock; in its default rollback-journal mode a reader also
blocks a writer, and a writer that waits longer than the connection's busy timeout (5 s in Python's
sqlite3) fails with "database is locked". Write-ahead logging lets readers and one writer proceed together,
so the short writes of a few workers only queue behind each other. The mode is stored in the database
file, so setting it once, when the parent process opens the store before any worker starts, covers every
later connection. Other backends (a ``mlflow server``, PostgreSQL) are left as they are.
"""
from __future__ import annotations

import sqlite3

from mlflow.tracking import MlflowClient
from sqlalchemy.engine import make_url


def open_store(uri: str, experiment: str) -> tuple[MlflowClient, str]:
    """A client for ``uri`` and the id of ``experiment`` (created if new); sqlite stores switch to WAL."""
    client = MlflowClient(uri)
    found = client.get_experiment_by_name(experiment)  # an sqlite store gets its tables here
    experiment_id = found.experiment_id if found else client.create_experiment(experiment)
    if uri.startswith("sqlite:"):
        use_wal(uri)
    return client, experiment_id


def use_wal(uri: str) -> None:
    """Put the sqlite database of ``uri`` (``sqlite:///path``) in write-ahead-log mode."""
    path = make_url(uri).database
    if not path or path == ":memory:":
        return
    with sqlite3.connect(path, timeout=30) as connection:
        connection.execute("PRAGMA journal_mode=WAL")
