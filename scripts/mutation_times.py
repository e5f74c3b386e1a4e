"""A pytest plugin (``-p mutation_times``) for scripts/mutation.py: each test's setup + call + teardown
seconds and the tests that failed, written as JSON to the file ``$CG_MUTATION_TIMES`` names at the end."""
from __future__ import annotations

import json
import os
from pathlib import Path

TIMES_ENV = "CG_MUTATION_TIMES"
_times: dict[str, float] = {}
_failed: set[str] = set()


def pytest_runtest_logreport(report) -> None:
    _times[report.nodeid] = _times.get(report.nodeid, 0.0) + report.duration
    if report.failed:
        _failed.add(report.nodeid)


def pytest_sessionfinish(session) -> None:
    if os.environ.get(TIMES_ENV):
        Path(os.environ[TIMES_ENV]).write_text(json.dumps({"times": _times, "failed": sorted(_failed)}))
