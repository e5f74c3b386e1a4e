"""The MLflow store: one place that connects, creates the tables and the experiment, makes sqlite safe for
several writers, and ends the runs of dead processes.

Several processes write to one store when a multirun uses the parallel launcher or a sweep has several
workers. On a fresh sqlite file each of them would create MLflow's tables at once (one then dies with
"duplicate column name"), so the first connection, which creates them, holds a file lock beside the
database. sqlite serialises writers with a file lock; in its default rollback-journal mode a reader also
blocks a writer, and a writer that waits longer than the connection's busy timeout (5 s in Python's
sqlite3) fails with "database is locked". Write-ahead logging lets readers and one writer proceed together,
so the short writes of a few workers only queue behind each other; the mode is stored in the file.
Other backends (a ``mlflow server``, PostgreSQL) are left as they are.
"""
from __future__ import annotations

import fcntl
import logging
import re
import sqlite3
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import requests
import sqlalchemy
from mlflow.entities import Run
from mlflow.exceptions import MlflowException
from mlflow.tracking import MlflowClient
from sqlalchemy.engine import make_url
from sqlalchemy.exc import SQLAlchemyError
from sqlalchemy.pool import NullPool

from cg.errors import UserError
from cg.tracking.liveness import reap

SCHEMA_LOGGERS = ("mlflow.store.db.utils", "alembic.runtime.migration")
# MLflow 3's UI opens an experiment of this kind on its training runs (otherwise on the GenAI tracing page)
EXPERIMENT_TAGS = {"mlflow.experimentKind": "custom_model_development"}


def open_store(uri: str, experiment: str, create: bool = True) -> tuple[MlflowClient, str]:
    """A client for ``uri`` and the id of ``experiment`` (created if new, unless ``create`` is False: then a
    missing store or experiment is a ``UserError``). Runs left RUNNING by dead processes are ended FAILED."""
    path = sqlite_path(uri)
    if path is not None and not create and not path.is_file():
        raise UserError(f"tracking URI {uri}: no such store ({path} does not exist)")
    with _schema_lock(path, uri), _quiet(*SCHEMA_LOGGERS):
        client = client_for(uri)
        with _refused(uri):  # a store that answers but refuses us
            found = client.get_experiment_by_name(experiment)  # a fresh sqlite store gets its tables here
        if found is None and not create:
            raise UserError(f"tracking URI {shown(uri)}: no experiment {experiment!r} in this store")
        experiment_id = found.experiment_id if found else _create(client, experiment, path)
        if found is not None and found.tags.get("mlflow.experimentKind") is None:
            client.set_experiment_tag(experiment_id, "mlflow.experimentKind", EXPERIMENT_TAGS["mlflow.experimentKind"])
        if path is not None:
            use_wal(path)
    reap(client, experiment_id, by=" ".join(["python", *sys.argv]))
    return client, experiment_id


def client_for(uri: str) -> MlflowClient:
    """A client of the store at ``uri``; a ``UserError`` when its scheme is unknown or nothing answers there."""
    knock(uri)
    with _refused(uri):  # an unknown scheme or database driver
        return MlflowClient(uri)


@contextmanager
def _refused(uri: str) -> Iterator[None]:
    try:
        yield
    except (MlflowException, SQLAlchemyError) as error:
        raise UserError(f"tracking URI {shown(uri)}: {error}") from None


def shown(uri: str) -> str:
    """``uri`` (or a command line holding URIs) with each password as ``***``: messages end up in logs and
    terminals, commands in MLflow."""
    return re.sub(r"(//[^:/@]+):[^@/]*@", r"\1:***@", uri)


def find_run(client: MlflowClient, run_id: str, uri: str) -> Run:
    """The run ``run_id`` of the store at ``uri``; a ``UserError`` naming it when there is none."""
    try:
        return client.get_run(run_id)
    except MlflowException:
        raise UserError(f"--run {run_id}: no such run in {uri}") from None


def knock(uri: str, name: str = "tracking URI") -> None:
    """Knock once on a server store (``name`` says which option gave ``uri``): MLflow retries an unreachable one
    for minutes (a database ~100 s, an ``mlflow server`` ~4 min) and Optuna ends in a traceback, where a
    mistyped host or port deserves one line now. A sqlite file's folder is made, as our stores' are."""
    scheme, database = uri.split(":", 1)[0].split("+", 1)[0], sqlite_path(uri)
    try:
        if database is not None:
            _sqlite_folder(database, uri, name)
        elif scheme in ("http", "https"):
            requests.get(f"{uri.rstrip('/')}/health", timeout=10)
        elif scheme in ("postgresql", "mysql", "mssql"):
            engine = sqlalchemy.create_engine(uri, poolclass=NullPool)
            with engine.connect():
                pass
            engine.dispose()
    except requests.exceptions.SSLError:
        return  # certificates are MLflow's to configure (MLFLOW_TRACKING_INSECURE_TLS, ..._SERVER_CERT_PATH)
    except ImportError as error:
        raise UserError(f"{name} {shown(uri)}: its database driver is not installed ({error})") from None
    except (requests.exceptions.ConnectionError, requests.exceptions.Timeout, SQLAlchemyError) as error:
        raise UserError(f"{name} {shown(uri)}: no store answers there ({_reason(error)})") from None


def _reason(error: BaseException) -> str:
    """The socket's own words where there are some ("Connection refused"), else the message's first line."""
    text = str(error).strip()
    found = re.search(r"\[Errno -?\d+\] ([^'\"()\]]+)", text)
    return found.group(1).strip() if found else (text.splitlines() or [type(error).__name__])[0]


@contextmanager
def _quiet(*names: str) -> Iterator[None]:
    """Loggers at WARNING for a while: creating a store's tables logs a dozen INFO lines on stderr."""
    loggers = [logging.getLogger(name) for name in names]
    levels = [logger.level for logger in loggers]
    for logger in loggers:
        logger.setLevel(logging.WARNING)
    try:
        yield
    finally:
        for logger, level in zip(loggers, levels):
            logger.setLevel(level)


def sqlite_path(uri: str) -> Path | None:
    """The database file of a ``sqlite:///path`` URI (None for other stores and in-memory sqlite)."""
    if not uri.startswith("sqlite:"):
        return None
    database = make_url(uri).database
    return Path(database) if database and database != ":memory:" else None


def _sqlite_folder(path: Path, uri: str, name: str) -> None:
    """Make the folder of a sqlite database (sqlite makes none); a ``UserError`` naming ``uri`` where it cannot."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise UserError(f"{name} {shown(uri)}: cannot make its folder {path.parent} ({error.strerror})") from None


@contextmanager
def _schema_lock(path: Path | None, uri: str) -> Iterator[None]:
    if path is None:
        yield
        return
    _sqlite_folder(path, uri, "tracking URI")
    with open(path.with_name(path.name + ".lock"), "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _create(client: MlflowClient, experiment: str, path: Path | None) -> str:
    """A new experiment; a sqlite store keeps its artifacts beside the database, wherever the command ran."""
    location = (path.resolve().parent / "mlruns" / experiment).as_uri() if path is not None else None
    try:
        return client.create_experiment(experiment, artifact_location=location, tags=EXPERIMENT_TAGS)
    except MlflowException:  # another process of a server store created it first
        found = client.get_experiment_by_name(experiment)
        if found is None:
            raise
        return found.experiment_id


def use_wal(path: Path) -> None:
    """Put the sqlite database at ``path`` in write-ahead-log mode."""
    with sqlite3.connect(path, timeout=30) as connection:
        connection.execute("PRAGMA journal_mode=WAL")
