"""Shared fixtures: the read-only data mirror and an isolated cache per test session."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def data_mirror() -> Path:
    """The local mirror of the public data files (``../shared/data`` unless CG_DATA_SOURCE says otherwise)."""
    path = Path(os.environ.get("CG_DATA_SOURCE", ROOT.parent / "shared" / "data")).resolve()
    if not (path / "MANIFEST.tsv").is_file():
        pytest.skip(f"no data mirror at {path}")
    return path
