"""reports/sweeps.md: one row per sweep study (param ``sweep.study``) and a figure of its trials beside it."""
from __future__ import annotations

import re

import mlflow
import pandas as pd
import yaml
from mlflow.exceptions import MlflowException

from cg.report.markdown import fmt, table
from cg.report.page import Inputs, Page, used_runs
from cg.report.plots import sweep_png
from cg.report.runs import STUDY, ParentRun, latest_per

AXES = {"T": "params.loss.temperature", "K": "params.sampling.k"}


def figure_name(study: str) -> str:
    return "sweep_" + re.sub(r"[^A-Za-z0-9_.-]", "_", study) + ".png"


def trials_of(trials: pd.DataFrame, study: str) -> pd.DataFrame:
    """The newest run of each trial number of one study, by trial number."""
    runs = latest_per(trials[trials[STUDY] == study], ["sweep.trial"])
    number = pd.to_numeric(runs["params.sweep.trial"], errors="coerce")
    return runs.assign(_trial=number).sort_values(["_trial", "run_id"]).drop(columns="_trial")


def search_space(runs: pd.DataFrame) -> list[str]:
    """The keys the study searched, from the ``sweep.yaml`` its parent run logged; empty when unreadable."""
    column = "tags.mlflow.parentRunId"
    for parent in sorted(runs[column].dropna().unique()) if column in runs else []:
        try:
            spec = yaml.safe_load(mlflow.artifacts.load_text(f"runs:/{parent}/sweep.yaml")) or {}
        except (MlflowException, OSError):  # a study parent from before sweep.yaml was logged, or none at all
            continue
        return sorted(spec.get("params") or {})
    return []


def state_counts(runs: pd.DataFrame, parents: dict[str, ParentRun]) -> str:
    """``complete / pruned / failed`` trial counts the study's parent run recorded, or ``-``."""
    column = "tags.mlflow.parentRunId"
    for parent in sorted(runs[column].dropna().unique()) if column in runs else []:
        metrics = parents[parent].metrics if parent in parents else {}
        if "n_complete" in metrics:
            return " / ".join(str(int(metrics.get(f"n_{s}", 0))) for s in ("complete", "pruned", "fail"))
    return "-"


def swept(runs: pd.DataFrame) -> list[str]:
    """The params the study searched; without its search space, those that vary across trials, plus T and K."""
    space = [f"params.{k}" for k in search_space(runs) if f"params.{k}" in runs]
    if space:
        return space
    params = [c for c in runs.columns if c.startswith("params.") and not c.startswith("params.sweep.")]
    varying = {c for c in params if runs[c].nunique(dropna=False) > 1}
    return sorted(varying | {c for c in AXES.values() if c in runs})


def value(text: str) -> str:
    """A param as logged, floats shortened to 4 significant digits (Optuna suggests 0.06824078427098834)."""
    try:
        number = float(text)
    except (TypeError, ValueError):
        return str(text)
    return str(text) if number.is_integer() and "." not in str(text) else f"{number:.4g}"


def best_of(runs: pd.DataFrame) -> pd.Series | None:
    """The trial with the highest val mAP (ties: the lowest trial number), or None when none logged it."""
    scored = runs.dropna(subset=["metrics.best_val_mAP"]) if "metrics.best_val_mAP" in runs else runs.iloc[0:0]
    return None if scored.empty else scored.loc[scored["metrics.best_val_mAP"].idxmax()]


def points_of(runs: pd.DataFrame, best: pd.Series | None) -> pd.DataFrame:
    frame = pd.DataFrame({name: pd.to_numeric(runs[column], errors="coerce") if column in runs else float("nan")
                          for name, column in AXES.items()}, index=runs.index)
    frame["val"] = pd.to_numeric(runs.get("metrics.best_val_mAP"), errors="coerce")
    frame["best"] = runs["run_id"].eq(None if best is None else best["run_id"])
    return frame


def study_row(study: str, runs: pd.DataFrame, best: pd.Series | None, parents: dict[str, ParentRun]) -> dict:
    params = "-" if best is None else ", ".join(f"`{c.removeprefix('params.')}={value(best[c])}`" for c in swept(runs))
    return {"study": study, "finished trials": str(len(runs)), "complete / pruned / failed": state_counts(runs, parents),
            "best val mAP": fmt(None if best is None else best["metrics.best_val_mAP"]),
            "best trial": "-" if best is None else str(best["params.sweep.trial"]),
            "its test mAP": fmt(None if best is None else best.get("metrics.test_mAP")),
            "best params": params, "figure": f"[{figure_name(study)}]({figure_name(study)})"}


def build(inputs: Inputs) -> Page:
    trials = inputs.trials
    studies = sorted(trials[STUDY].dropna().unique()) if not trials.empty else []
    rows, figures, sections, missing, used = [], {}, [], [], []
    for study in studies:
        runs = trials_of(trials, study)
        used.append(runs)
        best = best_of(runs)
        rows.append(study_row(study, runs, best, inputs.parents))
        figures[figure_name(study)] = sweep_png(points_of(runs, best), f"{study}: val mAP per trial")
        sections.append(f"## {study}\n\n![val mAP against T and K, {study}]({figure_name(study)})\n")
        if best is None:
            missing.append(f"{study}: no trial logged `best_val_mAP`, so there is no best trial.")
    if not studies:
        missing.append("No sweep studies: no finished run carries the param `sweep.study`.")
    intro = ("One row per Optuna study (param `sweep.study`): its finished trials (the newest run of each "
             "trial number) and the trial states its parent run recorded (pruned trials end KILLED in MLflow). Trials are ranked by val mAP (`best_val_mAP`), never by test mAP; `best params` "
             "lists the params that vary across the study's trials (and T, K).\n")
    body = [intro, "## Studies\n", table(rows) if rows else "_No sweep studies yet._\n", *sections]
    return Page("sweeps.md", "Sweeps: Optuna studies over T, K and the rest", "sweep studies: trials, best val mAP, best params, figures",
                used_runs(used), body, missing, figures)
