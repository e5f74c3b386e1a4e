"""A pytest plugin (``-p mutation_times``) for scripts/mutation.py: each test's setup + call + teardown
seconds, written as JSON to the file ``$CG_MUTATION_TIMES`` names when the session ends."""
from __future__ import annotations

import json
import os
from pathlib import Path

TIMES_ENV = "CG_MUTATION_TIMES"
_times: dict[str, float] = {}


def pytest_runtest_logreport(report) -> None:
    _times[report.nodeid] = _times.get(report.nodeid, 0.0) + report.duration


def pytest_sessionfinish(session) -> None:
    if os.environ.get(TIMES_ENV):
        Path(os.environ[TIMES_ENV]).write_text(json.dumps(_times))
