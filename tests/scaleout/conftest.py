"""Session-wide servers for the scale-out tests: one PostgreSQL cluster, a tracking server over it, and a
tracking server over a sqlite file (both serve artifacts). Each test writes to experiments and databases of
its own, so they share the servers without seeing each other's runs."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests.services import Postgres, Unavailable, postgres, tracking_server


@pytest.fixture(scope="session")
def pg() -> Postgres:
    """The cluster; without PostgreSQL the tests that need it skip, saying why, except on CI (CI=true), where
    .ci/run installs it and they fail instead."""
    try:
        with postgres() as cluster:
            yield cluster
    except Unavailable as missing:
        if os.environ.get("CI") == "true":
            pytest.fail(f"{missing}: CI must run the scale-out tests (.ci/run installs PostgreSQL)")
        pytest.skip(str(missing))


@pytest.fixture(scope="session")
def pg_server(pg, tmp_path_factory) -> str:
    """A tracking server whose backend store is a PostgreSQL database; yields its URL."""
    home = tmp_path_factory.mktemp("pg-server")
    with tracking_server(pg.create_database("mlflow"), home / "artifacts", home / "server.log") as url:
        yield url


@pytest.fixture(scope="session")
def file_store(tmp_path_factory) -> str:
    """The sqlite file that ``file_server`` serves (a command may write to it directly too)."""
    return f"sqlite:///{tmp_path_factory.mktemp('file-server') / 'mlflow.db'}"


@pytest.fixture(scope="session")
def file_server(file_store) -> str:
    """A tracking server over a sqlite file; yields its URL."""
    home = Path(file_store.removeprefix("sqlite:///")).parent
    with tracking_server(file_store, home / "artifacts", home / "server.log") as url:
        yield url
