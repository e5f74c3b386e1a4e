"""Shared fixtures: the read-only data mirror, an isolated data cache, real Hydra composition, a tmp MLflow store."""
from __future__ import annotations

import os
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import open_dict


ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf"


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


@pytest.fixture
def tracking_uri(tmp_path, monkeypatch) -> str:
    """A fresh sqlite MLflow store for one test (artifacts beside it)."""
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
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
