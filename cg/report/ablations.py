"""reports/ablations.md: one table per ablation axis, every other axis at the paper setting."""
from __future__ import annotations

import pandas as pd

from cg.evaluate.figures import png
from cg.report import grids
from cg.report.defaults import ablation_grids, options
from cg.report.markdown import fmt_seeds, signed, table
from cg.report.page import Inputs, Page, used_runs
from cg.report.plots import lines_figure
from cg.report.recipes import other_configurations, recipe, split
from cg.report.runs import mean_std, per_seed, select

AXES = [  # (title, the param that varies)
    ("Loss", "loss"),
    ("Edges", "edges"),
    ("Sampling", "sampling"),
    ("Model", "model"),
    ("K: negatives per sample", "sampling.k"),
    ("T: temperature", "loss.temperature"),
]


def numeric(defaults: dict, axis: str) -> bool:
    return isinstance(defaults[axis], (int, float)) and not isinstance(defaults[axis], bool)


def split_by_recipe(runs: pd.DataFrame, defaults: dict, axis: str) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(the runs at the paper setting in every key but ``axis``, the runs with the paper's group choices,
    T and K, ``axis`` aside, that changed something else: a debugging run's ``train.epochs``)."""
    close = select(runs, **{k: v for k, v in defaults.items() if k != axis})
    return split(close, recipe(()), (axis,))


def value_runs(others: pd.DataFrame, defaults: dict, axis: str) -> dict[str, pd.DataFrame]:
    """``{option: newest run per seed}`` of ``others``, the runs that differ from the paper setting in
    ``axis`` alone."""
    column = f"params.{axis}"
    if others.empty or column not in others:
        return {}
    raw = others[column].dropna()
    if numeric(defaults, axis):
        values = pd.to_numeric(raw, errors="coerce").dropna()
        return {f"{v:g}": per_seed(others.loc[values.index[values == v]]) for v in sorted(values.unique())}
    return {v: per_seed(others.loc[raw.index[raw == v]]) for v in sorted(raw.unique())}


def candidates(defaults: dict, axis: str) -> tuple[list[str], str | None]:
    """(the values the axis should have, the ablation grid that lists them if any)."""
    grid = ablation_grids().get(axis)
    name = grid[0] if grid else None
    if numeric(defaults, axis):
        values = {f"{float(v):g}" for v in (grid[1] if grid else [])} | {f"{defaults[axis]:g}"}
        return sorted(values, key=float), name
    return (grid[1] if grid else options(axis)), name


def rows_of(cells: dict[str, pd.DataFrame], default: str) -> list[dict]:
    base = mean_std(cells.get(default, pd.DataFrame()), "test_mAP")
    rows = []
    for value, runs in cells.items():
        test = mean_std(runs, "test_mAP")
        gain = "-" if base is None or test is None or value == default else signed(test[0] - base[0])
        rows.append({"option": value + (" (default)" if value == default else ""),
                     "test mAP": fmt_seeds(test), "Δ mAP vs default": gain,
                     "test Hit@1": fmt_seeds(mean_std(runs, "test_hit1")),
                     "val mAP": fmt_seeds(mean_std(runs, "best_val_mAP"))})
    return rows


def missing_of(title: str, axis: str, cells: dict, wanted: list[str], grid: str | None) -> list[str]:
    absent = [v for v in wanted if v not in cells]
    lines = []
    if absent:
        also = f" (or the whole grid: `python -m cg.run -m +ablation={grid}`)" if grid else ""
        lines.append(f"{title}: {', '.join(f'`{v}`' for v in absent)} not run at the paper setting; "
                     f"`python -m cg.run -m {axis}={','.join(absent)}`{also}.")
    if len(wanted) == 1 and grid is None and len(cells) <= 1:
        lines.append(f"{title}: only the default has runs and no grid in `conf/ablation/` sweeps `{axis}`; "
                     f"other values: `python -m cg.run -m {axis}=A,B,...`.")
    return lines


def curve(cells: dict[str, pd.DataFrame], metric: str) -> pd.DataFrame:
    """``x, mean, std, n`` of ``metric`` over seeds, one row per numeric option that has runs."""
    rows = [(float(value), *stats) for value, runs in cells.items() if (stats := mean_std(runs, metric))]
    return pd.DataFrame(rows, columns=["x", "mean", "std", "n"])


def figure_of(title: str, axis: str, cells: dict[str, pd.DataFrame]) -> dict[str, bytes]:
    """A numeric axis as lines: test and val mAP against its values (T on a log scale)."""
    curves = {"test mAP": curve(cells, "test_mAP"), "val mAP (selection)": curve(cells, "best_val_mAP")}
    name = f"ablation_{axis.replace('.', '_')}.png"
    return {name: png(lines_figure(curves, f"{axis} ({title.split(':')[0]})", f"{title}, other axes at the paper "
                                   "setting", log_x=axis == "loss.temperature"))}


def section(inputs: Inputs, title: str, axis: str) -> tuple[str, list[pd.DataFrame], list[str], dict[str, bytes]]:
    defaults = inputs.defaults
    default = f"{defaults[axis]:g}" if numeric(defaults, axis) else str(defaults[axis])
    kept, left = split_by_recipe(inputs.runs, defaults, axis)
    cells = value_runs(kept, defaults, axis)
    wanted, grid = candidates(defaults, axis)
    body = table(rows_of(cells, default)) if cells else "_No runs at the paper setting._\n"
    left_out = other_configurations(left, recipe(()), (axis,), "the paper's other choices")
    body += f"\n{left_out}\n" if left_out else ""
    figures = figure_of(title, axis, cells) if cells and numeric(defaults, axis) else {}
    body += "".join(f"\n![{title}: mAP against {axis}]({name})\n" for name in figures)
    return (f"## {title} (`{axis}`)\n\n{body}", list(cells.values()), missing_of(title, axis, cells, wanted, grid),
            figures)


def setting(defaults: dict) -> str:
    return ", ".join(f"`{k}={v}`" for k, v in defaults.items())


def build(inputs: Inputs) -> Page:
    sections = ["Each table varies one axis; every other axis stays at the paper setting "
                f"({setting(inputs.defaults)}). Mean ± std over seeds (n=seeds); val mAP is the model-selection "
                "score. Sweep trials are not counted here (see sweeps.md).\n"]
    used, missing, figures = [], [], {}
    for title, axis in AXES:
        text, runs, absent, drawn = section(inputs, title, axis)
        sections.append(text)
        used += runs
        missing += absent
        figures.update(drawn)
    full, full_runs, heatmaps = grids.full_grid_section(inputs)
    sections += [s for s in (full, grids.walltime_section(inputs)) if s]
    used.append(full_runs)
    figures.update(heatmaps)
    return Page("ablations.md", "Ablations: one axis at a time", "one table per ablation axis (loss, edges, sampling, model, K, T)",
                used_runs(used), sections, missing, figures)
