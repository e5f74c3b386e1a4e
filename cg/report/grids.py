"""The ablation grids as run: wall time of every ``+ablation=`` multirun, and the full grid summarised
per axis (the mean over every combination of the other axes) with its best configuration by val mAP."""
from __future__ import annotations

import re

import pandas as pd

from cg.evaluate.figures import png
from cg.report.defaults import grid_axes
from cg.report.markdown import fmt, fmt_mean_std, table
from cg.report.page import Inputs
from cg.report.plots import heatmaps_figure
from cg.report.recipes import other_configurations, recipe, split
from cg.report.runs import ParentRun, mean_std, select

FULL = "full"


def ablation_parents(inputs: Inputs) -> list[tuple[str, ParentRun]]:
    """The parents of ``+ablation=`` multiruns among the runs, oldest first."""
    found = [(i, p) for i, p in inputs.parents.items() if re.search(r"\+ablation=\S+", p.command)]
    return sorted(found, key=lambda item: (item[1].start_ms, item[0]))


def minutes(seconds: float | None) -> str:
    return "still running" if seconds is None else f"{seconds / 60:.1f} min"


def walltime_section(inputs: Inputs) -> str:
    """One row per ablation multirun: its command, finished jobs, wall time (its parent run's start to end)."""
    column = "tags.mlflow.parentRunId"
    rows = []
    for run_id, parent in ablation_parents(inputs):
        jobs = int((inputs.runs[column] == run_id).sum()) if column in inputs.runs else 0
        per_job = "-" if parent.wall_s is None or not jobs else f"{parent.wall_s / jobs:.1f} s"
        rows.append({"command": f"`{parent.command}`", "finished jobs": str(jobs), "wall time": minutes(parent.wall_s),
                     "wall time per job": per_job})
    if not rows:
        return ""
    return ("## Wall time of the grids\n\nFrom each multirun's MLflow parent run (start to end), on the machine "
            "that ran it; jobs run as the command says (`hydra/launcher=parallel`: 2 at a time).\n\n" + table(rows))


def heatmaps(runs: pd.DataFrame, axes: list[str]) -> dict[str, bytes]:
    """Mean val mAP (the selection metric) and test mAP over the grid, for the first two axes against each
    other and the last two against each other, each cell averaging the other axes' combinations."""
    pairs = [tuple(axes[i:i + 2]) for i in range(0, len(axes) - 1, 2)]
    panels = []
    for rows, columns in pairs:
        for metric, label in (("best_val_mAP", "val mAP"), ("test_mAP", "test mAP")):
            grid = runs.pivot_table(index=f"params.{rows}", columns=f"params.{columns}",
                                    values=f"metrics.{metric}", aggfunc="mean")
            panels.append((f"{label}: {rows} x {columns}", grid.rename_axis(index=rows, columns=columns)))
    return {"ablation_full_grid.png": png(heatmaps_figure(panels, "The full grid, averaged over the other axes"))}


def grid_runs(runs: pd.DataFrame, axes: list[str]) -> tuple[pd.DataFrame, str]:
    """(the ``+ablation=full`` runs that ran the grid's recipe, free in its axes and the paper's everywhere
    else; a sentence on those that changed something else, ``""`` when none)."""
    cell = recipe((f"+ablation={FULL}",))
    kept, left = split(select(runs, ablation=FULL), cell, free=tuple(axes))
    return kept, other_configurations(left, cell, tuple(axes), f"`+ablation={FULL}`")


def full_grid_section(inputs: Inputs) -> tuple[str, pd.DataFrame, dict[str, bytes]]:
    """Per-axis means over the ``+ablation=full`` runs, heatmaps of axis pairs, and the grid's best
    configuration by val mAP."""
    axes = grid_axes(FULL)
    runs, left_out = grid_runs(inputs.runs, axes)
    if runs.empty:
        return left_out and f"## The full grid (`+ablation={FULL}`)\n\n{left_out}\n", runs, {}
    parts = [f"## The full grid (`+ablation={FULL}`): {len(runs)} runs\n\n"
             "Each row averages the grid's runs with that option over every combination of the other axes "
             f"({' x '.join(f'`{a}`' for a in axes)}), so it shows an option's effect across settings, not at "
             f"the paper setting.{' ' + left_out if left_out else ''}\n"]
    for axis in axes:
        rows = []
        for option, group in runs.groupby(f"params.{axis}", sort=True):
            rows.append({"option": option, "runs": str(len(group)), "test mAP": fmt_mean_std(mean_std(group, "test_mAP")),
                         "val mAP": fmt_mean_std(mean_std(group, "best_val_mAP"))})
        parts.append(f"### `{axis}`\n\n" + table(rows))
    best = runs.loc[pd.to_numeric(runs["metrics.best_val_mAP"]).idxmax()]
    chosen = " ".join(f"{a}={best[f'params.{a}']}" for a in axes)
    parts.append(f"Best configuration by val mAP: `{chosen}` (seed {best.get('params.seed', '-')}): val mAP "
                 f"{fmt(best['metrics.best_val_mAP'])}, test mAP {fmt(best.get('metrics.test_mAP'))}.\n")
    figures = heatmaps(runs, axes) if len(axes) >= 2 else {}
    parts += [f"![the full grid as heatmaps]({name})\n" for name in figures]
    return "\n".join(parts), runs, figures
