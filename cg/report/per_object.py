"""Per-object AP read back from each run's ``test_per_object.csv`` artifact."""
from __future__ import annotations

import io
import math

import mlflow
import pandas as pd
from mlflow.exceptions import MlflowException

ARTIFACT = "test_per_object.csv"


def artifact_csv(artifact_uri: str, name: str, **read) -> pd.DataFrame | None:
    """The CSV artifact ``name`` of the run whose artifacts live at ``artifact_uri`` (the runs frame's column;
    ``read``: :func:`pandas.read_csv`'s options); None without it. Read from there, not through ``runs:/``,
    which fetches the whole run (params, metrics, tags) from the store twice per file."""
    try:
        text = mlflow.artifacts.load_text(f"{artifact_uri.rstrip('/')}/{name}")
    except (MlflowException, OSError):  # an older run or a failed upload has no such artifact
        return None
    return pd.read_csv(io.StringIO(text), **read)


def run_ap(artifact_uri: str) -> pd.Series | None:
    """``object -> AP`` of one run (objects scored several times, e.g. per image, averaged); None without the artifact."""
    frame = artifact_csv(artifact_uri, ARTIFACT, usecols=["object", "ap"])
    if frame is None:
        return None
    return frame.groupby("object")["ap"].mean()


def mean_ap(runs: pd.DataFrame) -> tuple[pd.Series, int]:
    """(``object -> AP`` averaged over ``runs`` (seeds) that have the artifact, sorted by object; how many had it)."""
    uris = runs.sort_values("run_id")["artifact_uri"] if not runs.empty else []
    found = [ap for ap in map(run_ap, uris) if ap is not None]
    if not found:
        return pd.Series(dtype=float), 0
    return average(found), len(found)


def average(aps: list[pd.Series]) -> pd.Series:
    """``object -> AP`` averaged over the ``object -> AP`` series of several runs (each object over the runs that
    scored it), sorted by object. Each mean is an exactly rounded sum (``math.fsum``) over its count: a
    float sum in the runs' order (their random ids) moved means in the last bit between two stores of the same
    runs, and with them the ties and zeros of a signed-rank test (p-values in the second digit)."""
    return pd.concat(aps).groupby(level=0).agg(lambda values: math.fsum(values) / len(values)).sort_index()
