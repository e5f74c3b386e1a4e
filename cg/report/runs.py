"""Reading finished job runs back from MLflow as one pandas frame."""
from __future__ import annotations

import mlflow
import pandas as pd

METRICS = ("mAP", "hit1", "hit3", "hit5", "mrr")


def load_runs(tracking_uri: str, experiment: str) -> pd.DataFrame:
    """Finished job runs (parents excluded) with ``params.*``, ``metrics.*``, ``tags.*`` columns; oldest first."""
    mlflow.set_tracking_uri(tracking_uri)
    if mlflow.get_experiment_by_name(experiment) is None:
        return pd.DataFrame()
    runs = mlflow.search_runs(
        experiment_names=[experiment],
        filter_string="attributes.status = 'FINISHED' and tags.`cg.role` = 'job'",
        output_format="pandas",
    )
    return runs.sort_values(["start_time", "run_id"]).reset_index(drop=True)


def select(runs: pd.DataFrame, **params: str) -> pd.DataFrame:
    """Runs whose params equal the given values (``method="baseline"``, ``encoder="vit"``, ...)."""
    if runs.empty:
        return runs
    mask = pd.Series(True, index=runs.index)
    for key, value in params.items():
        column = f"params.{key}"
        mask &= runs[column].eq(value) if column in runs else False
    return runs[mask]


def latest(runs: pd.DataFrame) -> pd.Series | None:
    """The newest of ``runs`` (a rerun replaces an older result), or None."""
    return None if runs.empty else runs.iloc[-1]


def latest_per(runs: pd.DataFrame, keys: list[str]) -> pd.DataFrame:
    """The newest run for each combination of the ``params.<key>`` values (reruns replace older ones)."""
    if runs.empty:
        return runs
    columns = [f"params.{k}" for k in keys]
    return runs.dropna(subset=columns).drop_duplicates(subset=columns, keep="last")


def mean_std(runs: pd.DataFrame, metric: str) -> tuple[float, float, int] | None:
    """Mean, sample standard deviation (0 for one run) and count of ``metrics.<metric>``, or None."""
    column = f"metrics.{metric}"
    if runs.empty or column not in runs:
        return None
    values = runs[column].dropna()
    if values.empty:
        return None
    return float(values.mean()), float(values.std(ddof=1)) if len(values) > 1 else 0.0, len(values)
