"""reports/sweeps.md: one row per sweep study (param ``sweep.study``) and Optuna's figures of its trials,
pruned ones included, beside it."""
from __future__ import annotations

import re

import optuna
import pandas as pd
from optuna.distributions import CategoricalDistribution

from cg.report.markdown import fmt, table
from cg.report.page import Inputs, Page, used_runs
from cg.report.plots_sweep import contour_png, history_png
from cg.report.runs import STUDY, ParentRun, latest_per
from cg.report.sweep_study import AXES, optuna_study, pruned_runs, study_spec, swept


def figure_name(study: str, kind: str) -> str:
    """``sweep_<study>_<kind>.png``, the study's name made safe for a file name."""
    return "sweep_" + re.sub(r"[^A-Za-z0-9_.-]", "_", study) + f"_{kind}.png"


def trials_of(trials: pd.DataFrame, study: str) -> pd.DataFrame:
    """The newest run of each trial number of one study, by trial number."""
    runs = latest_per(trials[trials[STUDY] == study], ["sweep.trial"])
    number = pd.to_numeric(runs["params.sweep.trial"], errors="coerce")
    return runs.assign(_trial=number).sort_values(["_trial", "run_id"]).drop(columns="_trial")


def state_counts(runs: pd.DataFrame, parents: dict[str, ParentRun]) -> str:
    """``complete / pruned / failed`` trial counts the study's parent run recorded, or ``-``."""
    column = "tags.mlflow.parentRunId"
    for parent in sorted(runs[column].dropna().unique()) if column in runs else []:
        metrics = parents[parent].metrics if parent in parents else {}
        if "n_complete" in metrics:
            return " / ".join(str(int(metrics.get(f"n_{s}", 0))) for s in ("complete", "pruned", "fail"))
    return "-"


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


def contour_params(study: optuna.Study) -> tuple[str, str] | None:
    """The two params of the contour: T and K when both were searched, else the first two numeric ones by name."""
    numeric = sorted({k for t in study.trials for k, d in t.distributions.items()
                      if not isinstance(d, CategoricalDistribution)})
    axes = [c.removeprefix("params.") for c in AXES.values()]
    if set(axes) <= set(numeric):
        return axes[0], axes[1]
    return (numeric[0], numeric[1]) if len(numeric) >= 2 else None


def figures_of(name: str, study: optuna.Study, objective: str) -> dict[str, bytes]:
    """``{file: PNG}``: the study's history, and its contour when two numeric params were searched."""
    figures = {figure_name(name, "history"): history_png(study, objective, f"{name}: {objective} per trial")}
    pair = contour_params(study)
    if pair:
        figures[figure_name(name, "contour")] = contour_png(study, pair, objective, f"{name}: {pair[0]} x {pair[1]}")
    return figures


def study_row(study: str, runs: pd.DataFrame, best: pd.Series | None, parents: dict[str, ParentRun],
              columns: list[str], pruned: int, figures: list[str]) -> dict:
    params = "-" if best is None else ", ".join(f"`{c.removeprefix('params.')}={value(best[c])}`" for c in columns)
    return {"study": study, "finished trials": str(len(runs)), "pruned trials": str(pruned),
            "complete / pruned / failed": state_counts(runs, parents),
            "best val mAP": fmt(None if best is None else best["metrics.best_val_mAP"]),
            "best trial": "-" if best is None else str(best["params.sweep.trial"]),
            "its test mAP": fmt(None if best is None else best.get("metrics.test_mAP")),
            "best params": params, "figures": ", ".join(f"[{f}]({f})" for f in figures)}


def section(study: str, figures: dict[str, bytes], pruned: int) -> str:
    lines = [f"## {study}\n"]
    for name in figures:
        what = "history" if name.endswith("_history.png") else "contour"
        lines.append(f"![{study}: {what}]({name})\n")
    lines.append(f"History: each complete trial's objective and the best so far (Optuna's plot); the {pruned} "
                 "pruned trials as grey crosses at the last val mAP they reported before the pruner stopped them. "
                 "Contour (where drawn): Optuna's interpolation of the complete trials' objective, other searched "
                 "params varying underneath; pruned trials as grey crosses where they were.\n")
    return "\n".join(lines)


def build(inputs: Inputs) -> Page:
    trials = inputs.trials
    studies = sorted(trials[STUDY].dropna().unique()) if not trials.empty else []
    rows, figures, sections, missing, used = [], {}, [], [], []
    for study in studies:
        runs = trials_of(trials, study)
        used.append(runs)
        spec, pruned = study_spec(runs), pruned_runs(runs, study)
        columns = swept(runs, spec)
        drawn = figures_of(study, optuna_study(runs, pruned, spec, columns), spec.get("objective", "best_val_mAP"))
        best = best_of(runs)
        rows.append(study_row(study, runs, best, inputs.parents, columns, len(pruned), list(drawn)))
        figures.update(drawn)
        sections.append(section(study, drawn, len(pruned)))
        if best is None:
            missing.append(f"{study}: no trial logged `best_val_mAP`, so there is no best trial.")
    if not studies:
        missing.append("No sweep studies: no finished run carries the param `sweep.study`.")
    intro = ("One row per Optuna study (param `sweep.study`): its finished trials (the newest run of each "
             "trial number), its pruned trials (runs ended KILLED, not counted as used runs) and the trial "
             "states its parent run recorded. Trials are ranked by val mAP (`best_val_mAP`), never by test mAP; "
             "`best params` lists the params the study searched (from the `sweep.yaml` its parent logged; "
             "without one, those that vary across its trials, and T, K). The figures are Optuna's own, drawn from "
             "the trials as MLflow holds them.\n")
    body = [intro, "## Studies\n", table(rows) if rows else "_No sweep studies yet._\n", *sections]
    return Page("sweeps.md", "Sweeps: Optuna studies over T, K and the rest",
                "sweep studies: trials, best val mAP, best params, Optuna's history and contour figures",
                used_runs(used), body, missing, figures)
