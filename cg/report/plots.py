"""The report's figures, each on a figure of its own (Agg, no pyplot state; ``cg.evaluate.figures.png`` writes
its deterministic bytes): ablation curves, grid heatmaps, grouped bars with intervals. The sweeps' Optuna figures are in ``cg.report.plots_sweep``."""
from __future__ import annotations

import matplotlib
import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from cg.evaluate.figures import new_figure

def lines_figure(curves: dict[str, pd.DataFrame], x_label: str, title: str, log_x: bool = False) -> Figure:
    """Mean ± std over seeds against an axis' values; ``curves``: name -> frame with columns x, mean, std, n."""
    figure = new_figure(6, 3.6)
    ax = figure.subplots()
    for name, points in curves.items():
        data = points.sort_values("x")
        ax.errorbar(data["x"], data["mean"], yerr=data["std"], marker="o", capsize=3, label=name)
    if log_x:
        ax.set_xscale("log")
    ax.set_xlabel(x_label)
    ax.set_ylabel("mAP (mean ± std over seeds)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    figure.tight_layout()
    return figure


def heatmaps_figure(panels: list[tuple[str, pd.DataFrame]], title: str) -> Figure:
    """One heatmap per ``(title, rows x columns table of values)``, each cell written out."""
    figure = new_figure(5.2 * len(panels), 4.4)
    for ax, (name, grid) in zip(figure.subplots(1, len(panels), squeeze=False)[0], panels):
        image = ax.imshow(grid.to_numpy(dtype=float), cmap="viridis", aspect="auto")
        ax.set_xticks(range(grid.shape[1]), [str(c) for c in grid.columns], rotation=40, ha="right", fontsize=7)
        ax.set_yticks(range(grid.shape[0]), [str(r) for r in grid.index], fontsize=7)
        for (row, column), value in np.ndenumerate(grid.to_numpy(dtype=float)):
            ax.text(column, row, "-" if np.isnan(value) else f"{value:.3f}", ha="center", va="center", fontsize=6,
                    color="white")
        ax.set_xlabel(grid.columns.name or "")
        ax.set_ylabel(grid.index.name or "")
        ax.set_title(name, fontsize=9)
        figure.colorbar(image, ax=ax, fraction=0.046, pad=0.04)
    figure.suptitle(title)
    figure.tight_layout()
    return figure


def bars_figure(panels: list[tuple[str, pd.DataFrame]], groups: list[str], bars: list[str], y_label: str,
             title: str) -> Figure:
    """Grouped bars with asymmetric error bars, one panel per ``(title, frame)`` stacked vertically.

    A frame has one row per drawn bar: ``group`` (one of ``groups``, the x ticks in order), ``bar`` (one of
    ``bars``: its slot within each group and its colour, the same in every panel), ``mean`` (the height) and
    ``low``, ``high`` (the interval's ends). A bar not in a frame leaves its slot empty.
    """
    colours = {bar: matplotlib.colormaps["tab20"](i % 20) for i, bar in enumerate(bars)}
    width = 0.84 / max(len(bars), 1)
    figure = new_figure(13, 0.6 + 3.4 * len(panels))
    axes = figure.subplots(len(panels), 1, squeeze=False, sharey=True)[:, 0]
    for ax, (name, frame) in zip(axes, panels):
        for slot, bar in enumerate(bars):
            rows = frame[frame["bar"] == bar]
            x = [groups.index(g) - 0.42 + width * (slot + 0.5) for g in rows["group"]]
            ax.bar(x, rows["mean"], width, color=colours[bar],
                   yerr=[rows["mean"] - rows["low"], rows["high"] - rows["mean"]], capsize=1.5,
                   error_kw={"linewidth": 0.7})
        ax.set_xticks(range(len(groups)), groups, fontsize=8)
        ax.set_xlim(-0.5, len(groups) - 0.5)
        ax.set_ylabel(y_label, fontsize=8)
        ax.set_title(name, fontsize=9)
        ax.grid(axis="y", alpha=0.3)
    figure.legend(handles=[Patch(color=colours[b], label=b) for b in bars], loc="center right", fontsize=7)
    figure.suptitle(title)
    figure.subplots_adjust(left=0.05, right=0.68, top=0.9, bottom=0.08, hspace=0.35)
    return figure
