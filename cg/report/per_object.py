"""Per-object AP read back from each run's ``test_per_object.csv`` artifact."""
from __future__ import annotations

import io
import math

import mlflow
import pandas as pd
from mlflow.exceptions import MlflowException

ARTIFACT = "test_per_object.csv"


def artifact_csv(run_id: str, name: str, **read) -> pd.DataFrame | None:
    """The CSV artifact ``name`` of one run (``read``: :func:`pandas.read_csv`'s options); None without it."""
    try:
        text = mlflow.artifacts.load_text(f"runs:/{run_id}/{name}")
    except (MlflowException, OSError):  # an older run or a failed upload has no such artifact
        return None
    return pd.read_csv(io.StringIO(text), **read)


def run_ap(run_id: str) -> pd.Series | None:
    """``object -> AP`` of one run (objects scored several times, e.g. per image, averaged); None without the artifact."""
    frame = artifact_csv(run_id, ARTIFACT, usecols=["object", "ap"])
    if frame is None:
        return None
    return frame.groupby("object")["ap"].mean()


def mean_ap(runs: pd.DataFrame) -> tuple[pd.Series, int]:
    """(``object -> AP`` averaged over ``runs`` (seeds) that have the artifact, sorted by object; how many had it)."""
    found = [ap for ap in (run_ap(r) for r in sorted(runs["run_id"])) if ap is not None] if not runs.empty else []
    if not found:
        return pd.Series(dtype=float), 0
    return average(found), len(found)


def average(aps: list[pd.Series]) -> pd.Series:
    """``object -> AP`` averaged over the ``object -> AP`` series of several runs (each object over the runs that
    scored it), sorted by object. Each mean is an exactly rounded sum (``math.fsum``) over its count: a
    float sum in the runs' order (their random ids) moved means in the last bit between two stores of the same
    runs, and with them the ties and zeros of a signed-rank test (p-values in the second digit)."""
    return pd.concat(aps).groupby(level=0).agg(lambda values: math.fsum(values) / len(values)).sort_index()
