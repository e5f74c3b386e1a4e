"""A sweep study rebuilt from its MLflow runs as an in-memory Optuna study, for Optuna's own figures.

Finished trial runs become COMPLETE trials (value: the study's objective), pruned ones (runs ended KILLED)
PRUNED trials carrying the ``val_mAP`` they logged per epoch, as Optuna's pruner saw it. The distributions
come from the ``sweep.yaml`` the study's parent run logged, or from the values the trials logged.
"""
from __future__ import annotations

import math

import mlflow
import optuna
import pandas as pd
import yaml
from mlflow.exceptions import MlflowException
from mlflow.tracking import MlflowClient
from optuna.distributions import BaseDistribution, CategoricalDistribution, FloatDistribution, IntDistribution
from optuna.trial import TrialState

from cg.report.runs import latest_per
from cg.sweep.spec import PRUNE_METRIC
from cg.tracking.liveness import STOPPED_TAG

AXES = {"T": "params.loss.temperature", "K": "params.sampling.k"}
PARENT = "tags.mlflow.parentRunId"
STOPPED = f"tags.{STOPPED_TAG}"


def study_spec(runs: pd.DataFrame) -> dict:
    """The ``sweep.yaml`` the parent run of ``runs`` (a study's trial runs) logged, as a mapping; ``{}`` when
    there is none or it cannot be read."""
    for parent in sorted(runs[PARENT].dropna().unique()) if PARENT in runs else []:
        try:
            spec = yaml.safe_load(mlflow.artifacts.load_text(f"runs:/{parent}/sweep.yaml"))
        except (MlflowException, OSError, yaml.YAMLError):  # a parent from before sweep.yaml was logged
            continue
        return spec if isinstance(spec, dict) else {}
    return {}


def swept(runs: pd.DataFrame, spec: dict) -> list[str]:
    """The param columns the study searched (``spec``'s ``params``); without them, those that vary across
    ``runs``, plus T and K."""
    space = [f"params.{k}" for k in sorted(spec.get("params") or {}) if f"params.{k}" in runs]
    if space:
        return space
    params = [c for c in runs.columns if c.startswith("params.") and not c.startswith("params.sweep.")]
    varying = {c for c in params if runs[c].nunique(dropna=False) > 1}
    return sorted(varying | {c for c in AXES.values() if c in runs})


def pruned_runs(runs: pd.DataFrame, study: str) -> pd.DataFrame:
    """The newest run the pruner stopped (KILLED, not interrupted) of each trial number of ``study`` that has no
    run in ``runs`` (its finished trials), read from the experiments of ``runs``; by trial number."""
    if runs.empty:
        return runs
    query = f"attributes.status = 'KILLED' and tags.`cg.role` = 'trial' and tags.`sweep.study` = '{study}'"
    found = mlflow.search_runs(experiment_ids=sorted(runs["experiment_id"].unique()), filter_string=query,
                               output_format="pandas")
    if STOPPED in found:  # KILLED by Ctrl-C, not by the pruner
        found = found[found[STOPPED] != "interrupted"]
    if found.empty or "params.sweep.trial" not in found:
        return found.iloc[0:0]
    found = latest_per(found.sort_values(["start_time", "run_id"]), ["sweep.trial"])
    found = found[~found["params.sweep.trial"].isin(runs["params.sweep.trial"])]
    return found.assign(_n=pd.to_numeric(found["params.sweep.trial"])).sort_values("_n").drop(columns="_n")


def intermediate(run_id: str) -> dict[int, float]:
    """``{epoch: val_mAP}`` the run logged at each evaluation (what the pruner read); empty when none."""
    return {m.step: m.value for m in MlflowClient().get_metric_history(run_id, PRUNE_METRIC)}


def _from_spec(raw: dict) -> BaseDistribution:
    if raw["type"] == "categorical":
        return CategoricalDistribution(list(raw["choices"]))
    if raw["type"] == "int":
        return IntDistribution(raw["low"], raw["high"], log=raw.get("log", False), step=raw.get("step") or 1)
    return FloatDistribution(raw["low"], raw["high"], log=raw.get("log", False), step=raw.get("step"))


def _observed(values: pd.Series) -> BaseDistribution:
    numbers = pd.to_numeric(values, errors="coerce")
    if numbers.isna().any():
        return CategoricalDistribution(sorted(values.astype(str).unique()))
    if not values.astype(str).str.contains(r"[.eE]").any():
        return IntDistribution(int(numbers.min()), int(numbers.max()))
    return FloatDistribution(float(numbers.min()), float(numbers.max()))


def value_of(text: str, distribution: BaseDistribution) -> object:
    """A logged param (a string) as the distribution's value: the choice it names, an int or a float."""
    if isinstance(distribution, CategoricalDistribution):
        return next((c for c in distribution.choices if str(c) == str(text)), None)
    return int(float(text)) if isinstance(distribution, IntDistribution) else float(text)


def _holds(distribution: BaseDistribution, values: pd.Series) -> bool:
    found = [value_of(v, distribution) for v in values]
    if isinstance(distribution, CategoricalDistribution):
        return None not in found
    return all(distribution.low <= v <= distribution.high for v in found)


def distributions(spec: dict, trials: pd.DataFrame, columns: list[str]) -> dict[str, BaseDistribution]:
    """``{key: distribution}`` of the searched param ``columns``: the spec's where it is readable and holds
    every value ``trials`` logged, else the observed range (integers, floats, or the strings as choices)."""
    found = {}
    for column in columns:
        key, values = column.removeprefix("params."), trials[column].dropna()
        if values.empty:
            continue
        try:
            distribution = _from_spec((spec.get("params") or {})[key])
            if not _holds(distribution, values):
                raise ValueError(f"{key}: logged values outside the spec")
        except (KeyError, TypeError, ValueError):  # no spec, an older or hand-written one: what the trials logged
            distribution = _observed(values)
        found[key] = distribution
    return found


def optuna_study(complete: pd.DataFrame, pruned: pd.DataFrame, spec: dict, columns: list[str]) -> optuna.Study:
    """An in-memory study with one trial per trial number ``0..max``, in order, so numbers match the real one.

    ``complete``: the finished trial runs (COMPLETE with ``metrics.<objective>``, FAIL without);
    ``pruned``: the KILLED ones (PRUNED, with their per-epoch ``val_mAP`` as intermediate values and the last
    one, or the run's last logged ``val_mAP``, as the value, as Optuna stores a pruned trial's); a number
    with neither is FAIL without params. ``columns``: the searched param columns.
    """
    objective = f"metrics.{spec.get('objective', 'best_val_mAP')}"
    direction = spec.get("direction", "maximize") if spec.get("direction") in ("maximize", "minimize") else "maximize"
    both = pd.concat([complete.assign(_pruned=False), pruned.assign(_pruned=True)])
    space = distributions(spec, both, columns)
    runs = {int(float(n)): run for n, (_, run) in zip(both["params.sweep.trial"], both.iterrows())}
    verbosity = optuna.logging.get_verbosity()
    optuna.logging.set_verbosity(optuna.logging.WARNING)  # no "A new study created in memory" line
    try:
        study = optuna.create_study(direction=direction, study_name=str(spec.get("name", "study")))
    finally:
        optuna.logging.set_verbosity(verbosity)
    for number in range(max(runs, default=-1) + 1):
        study.add_trial(_trial(runs.get(number), space, objective))
    return study


def _trial(run: pd.Series | None, space: dict[str, BaseDistribution], objective: str) -> optuna.trial.FrozenTrial:
    if run is None:
        return optuna.trial.create_trial(state=TrialState.FAIL)
    params = {k: value_of(run[f"params.{k}"], d) for k, d in space.items() if pd.notna(run.get(f"params.{k}"))}
    used = {k: space[k] for k in params}
    if run["_pruned"]:
        steps = intermediate(run["run_id"])
        last = steps[max(steps)] if steps else run.get(f"metrics.{PRUNE_METRIC}")
        value = None if last is None or not math.isfinite(float(last)) else float(last)
        return optuna.trial.create_trial(params=params, distributions=used, value=value, state=TrialState.PRUNED,
                                         intermediate_values=steps)
    score = run.get(objective)
    if score is None or not math.isfinite(float(score)):
        return optuna.trial.create_trial(params=params, distributions=used, state=TrialState.FAIL)
    return optuna.trial.create_trial(params=params, distributions=used, value=float(score))
