"""Reading finished job runs (and the multirun parents they nest under) back from MLflow as pandas frames."""
from __future__ import annotations

from dataclasses import dataclass

import mlflow
import pandas as pd
from mlflow.exceptions import MlflowException
from mlflow.tracking import MlflowClient

from cg.tracking.liveness import FAILURE_TAG

METRICS = ("mAP", "hit1", "hit3", "hit5", "mrr")
ROLES = ("job", "trial")  # cg.role of a run that evaluates something (a sweep trial is "trial")
STUDY = "params.sweep.study"  # set on every trial of a sweep study


def load_runs(tracking_uri: str, experiment: str, roles: tuple[str, ...] = ROLES) -> pd.DataFrame:
    """Finished runs whose ``cg.role`` is one of ``roles`` (parents excluded), with ``params.*``, ``metrics.*``,
    ``tags.*`` columns; oldest first."""
    mlflow.set_tracking_uri(tracking_uri)
    if mlflow.get_experiment_by_name(experiment) is None:
        return pd.DataFrame()
    found = [mlflow.search_runs(experiment_names=[experiment], output_format="pandas",
                                filter_string=f"attributes.status = 'FINISHED' and tags.`cg.role` = '{role}'")
             for role in roles]
    found = [f for f in found if not f.empty]
    if not found:
        return pd.DataFrame()
    runs = pd.concat(found).sort_values(["start_time", "run_id"]).reset_index(drop=True)
    # numpy-backed: pandas' default Arrow strings gather column by column, and a report selects rows of
    # hundreds of columns hundreds of times (a report of 20 runs took 15 s with them, 12 s without); then
    # copied into one block per dtype, as astype by column leaves hundreds (the main job's report: 59 -> 53 s)
    return runs.astype({c: object for c in runs.columns if pd.api.types.is_string_dtype(runs[c])}).copy()


def unfinished(tracking_uri: str, experiment: str, roles: tuple[str, ...] = ROLES) -> dict[str, int]:
    """How many runs of ``roles`` the reports leave out, by why: ``{"process died": n, "failed": n,
    "stopped": n, "running": n}`` (only the non-zero ones). A run whose process died is FAILED with the
    ``cg.failure`` tag; stopped runs are KILLED (a pruned sweep trial, an interrupted run)."""
    client = MlflowClient(tracking_uri)
    found = client.get_experiment_by_name(experiment)
    if found is None:
        return {}
    counts = {"process died": 0, "failed": 0, "stopped": 0, "running": 0}
    for run in client.search_runs([found.experiment_id], "attributes.status != 'FINISHED'", max_results=50000):
        if run.data.tags.get("cg.role") not in roles:
            continue
        status = run.info.status
        if status == "FAILED":
            counts["process died" if FAILURE_TAG in run.data.tags else "failed"] += 1
        else:
            counts["stopped" if status == "KILLED" else "running"] += 1
    return {why: n for why, n in counts.items() if n}


@dataclass(frozen=True)
class ParentRun:
    """A multirun's or a sweep study's parent run: its command and when it ran (ms since the epoch)."""

    command: str
    start_ms: int
    end_ms: int | None  # None while it runs
    metrics: dict[str, float]  # what it logged, e.g. a study's trial counts per state

    @property
    def wall_s(self) -> float | None:
        return None if self.end_ms is None else (self.end_ms - self.start_ms) / 1000


def parent_runs(runs: pd.DataFrame) -> dict[str, ParentRun]:
    """``{parent run id: ParentRun}`` for the parents the jobs nest under (``mlflow.parentRunId``).

    Parents are fetched one by one: a multirun or study parent may still be running or carry no ``cg.role``.
    """
    column = "tags.mlflow.parentRunId"
    if runs.empty or column not in runs:
        return {}
    client, parents = MlflowClient(), {}
    for run_id in sorted(runs[column].dropna().unique()):
        try:
            run = client.get_run(run_id)
        except MlflowException:  # a parent removed from the store leaves its jobs' own commands
            continue
        command = run.data.tags.get("cg.command")
        if command:
            parents[run_id] = ParentRun(command, run.info.start_time, run.info.end_time, run.data.metrics)
    return parents


def split_sweeps(runs: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(runs outside any sweep study, sweep-trial runs): trials never fill the paper's or the ablations' cells."""
    if runs.empty or STUDY not in runs:
        return runs, runs.iloc[0:0]
    trial = runs[STUDY].notna()
    return runs[~trial], runs[trial]


def _equals(column: pd.Series, value: object) -> pd.Series:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return pd.to_numeric(column, errors="coerce").eq(value)  # params are strings: "10" and "10.0" agree
    return column.eq(value)


def select(runs: pd.DataFrame, **params: object) -> pd.DataFrame:
    """Runs whose params equal the given values (``method="baseline"``; numbers compare as numbers)."""
    if runs.empty:
        return runs
    mask = pd.Series(True, index=runs.index)
    for key, value in params.items():
        column = f"params.{key}"
        mask &= _equals(runs[column], value) if column in runs else False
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


# params that label or place a run rather than change what it computes
LABELS = ("seed", "ablation", "experiment", "sweep.study", "sweep.trial", "train.progress", "train.tsne")
PLACES = ("paths", "tracking", "extract")


def config_key(runs: pd.DataFrame) -> pd.Series:
    """One string per run of every param that changes the result: ``LABELS``, ``PLACES`` and params that
    equal the seed in every run (interpolated from it, e.g. ``protocol.split.seed: ${seed}``) left out."""
    values = runs[[c for c in runs.columns if c.startswith("params.")]].fillna("").astype(str)
    seed = values.get("params.seed", pd.Series("", index=runs.index))
    follows_seed = values.eq(seed, axis=0).all()
    columns = sorted(c for c in values.columns if c[7:] not in LABELS and c[7:].split(".")[0] not in PLACES
                     and not follows_seed[c])
    return pd.Series(["\x1f".join(row) for row in values[columns].to_numpy()], index=runs.index, dtype=object)


def per_seed(runs: pd.DataFrame) -> pd.DataFrame:
    """The newest run of each seed, among the runs with the newest run's configuration: seeds of different
    configurations (say one learning rate rerun over three of five seeds) are never mixed. Runs that logged
    no seed count as one seed."""
    if runs.empty:
        return runs
    key = config_key(runs)
    runs = runs[key == key.iloc[-1]]
    seeds = runs["params.seed"].fillna("") if "params.seed" in runs else pd.Series("", index=runs.index)
    return runs[~seeds.duplicated(keep="last")]


def mean_std(runs: pd.DataFrame, metric: str) -> tuple[float, float, int] | None:
    """Mean, sample standard deviation (0 for one run) and count of ``metrics.<metric>``, or None."""
    column = f"metrics.{metric}"
    if runs.empty or column not in runs:
        return None
    values = runs[column].dropna()
    if values.empty:
        return None
    return float(values.mean()), float(values.std(ddof=1)) if len(values) > 1 else 0.0, len(values)
