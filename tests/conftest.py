"""Shared fixtures: the read-only data mirror, an isolated data cache, real Hydra composition, a tmp MLflow store."""
from __future__ import annotations

import os
import shutil
import sqlite3
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import open_dict

from hydra_plugins.cg_launchers import cap_threads, threads_per_job


ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf"
# The slowest files, slowest first (about a minute or more each with -n 0 on the 2-core machine): xdist hands a
# worker one file at a time, so a slow file started last keeps one worker busy after the other has finished.
SLOW_FILES = ("tests/test_entry_points.py", "tests/tracking/test_store.py", "tests/scaleout/test_multiruns.py",
              "tests/train/test_unseen_guards.py", "tests/sweep/test_sweep_study.py", "tests/train/test_pipeline.py",
              "tests/scaleout/test_sweep_workers.py", "tests/report/test_pages.py", "tests/report/test_unseen_page.py")


def pytest_configure(config) -> None:
    """xdist keeps the files in the order below (by default it puts the files with the most tests first), and
    each of its workers computes on its share of the cores, as the parallel launcher caps its workers: two
    workers of two torch threads each on 2 cores spend a third of their CPU time waiting on each other's
    threads (the train, model and graph tests took 111 s instead of 69)."""
    if hasattr(config.option, "loadscopereorder"):
        config.option.loadscopereorder = False
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))  # set in each worker, before this runs
    if workers > 1:
        cap_threads(threads_per_job(workers, None))


def pytest_collection_modifyitems(items) -> None:
    """The slow files first, each file's tests in their order."""
    rank = {path: i for i, path in enumerate(SLOW_FILES)}
    items.sort(key=lambda item: rank.get(item.nodeid.split("::")[0], len(rank)))


@pytest.fixture(scope="session")
def data_mirror() -> Path:
    """The local mirror of the public data files (``../shared/data`` unless CG_DATA_SOURCE says otherwise)."""
    path = Path(os.environ.get("CG_DATA_SOURCE", ROOT.parent / "shared" / "data")).resolve()
    if not (path / "MANIFEST.tsv").is_file():
        pytest.skip(f"no data mirror at {path}")
    return path


@pytest.fixture(scope="session")
def real_data(data_mirror, tmp_path_factory) -> Path:
    """Point the loaders at the mirror with a cache of this test session's own; returns the cache dir."""
    cache = tmp_path_factory.mktemp("cg-data")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("CG_DATA_SOURCE", str(data_mirror))
        patch.setenv("CG_DATA_DIR", str(cache))
        yield cache


@pytest.fixture(scope="session")
def empty_store(tmp_path_factory) -> Path:
    """A sqlite file holding the tables MLflow creates on a fresh store and nothing else (no experiment, not even
    Default, which the first client of a copy creates with its own artifact root, as on a fresh file). MLflow's
    schema migrations take seconds per fresh store; the tests that are about a fresh store start from none."""
    from mlflow.store.tracking.sqlalchemy_store import SqlAlchemyStore

    path = tmp_path_factory.mktemp("empty-store") / "mlflow.db"
    SqlAlchemyStore(f"sqlite:///{path}", str(path.parent / "mlruns")).engine.dispose()
    with sqlite3.connect(path) as connection:
        connection.execute("delete from experiment_tags")
        connection.execute("delete from experiments")
    return path


def new_store(empty_store: Path, path: Path) -> str:
    """The URI of a new MLflow store at ``path``, a copy of ``empty_store``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(empty_store, path)
    return f"sqlite:///{path}"


@pytest.fixture
def tracking_uri(empty_store, tmp_path, monkeypatch) -> str:
    """A new sqlite MLflow store for one test (artifacts beside it)."""
    uri = new_store(empty_store, tmp_path / "mlflow.db")
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    monkeypatch.chdir(tmp_path)  # the default artifact root ./mlruns lands in tmp_path
    return uri


def compose_config(overrides: list[str], tmp_path: Path, quick: bool = True):
    """The real config with ``overrides``, HydraConfig set as a run would have it; shrunk for tests."""
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("config", overrides=overrides, return_hydra_config=True)
    with open_dict(cfg):
        cfg.hydra.runtime.output_dir = str(tmp_path / "out")
        cfg.hydra.job.num = 0
        if quick:
            cfg.train.epochs = min(cfg.train.epochs, 30)
            cfg.train.progress = False
            cfg.train.tsne = False
    HydraConfig.instance().set_config(cfg)
    return cfg
