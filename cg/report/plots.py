"""The report's figures as deterministic PNG bytes: sweep trials against T and K, ablation curves, grid heatmaps."""
from __future__ import annotations

import numpy as np
import pandas as pd

from cg.evaluate.figures import new_figure, png

PANELS = (("T", "T (loss.temperature), log scale", True), ("K", "K (sampling.k)", False))


def panel(ax, points: pd.DataFrame, column: str, label: str, log: bool) -> None:
    data = points.dropna(subset=[column, "val"]).sort_values([column, "val"])  # sorted: same points, same bytes
    if data.empty:
        ax.text(0.5, 0.5, f"no trial logged {column}", ha="center", va="center", transform=ax.transAxes)
    else:
        ax.scatter(data[column], data["val"], s=18, color="tab:blue", label="trial")
        best = data[data["best"]]
        ax.scatter(best[column], best["val"], s=90, marker="*", color="tab:red", label="best val mAP")
        if log and (data[column] > 0).all():
            ax.set_xscale("log")
        ax.legend(loc="lower right", fontsize="small")
    ax.set_xlabel(label)
    ax.grid(alpha=0.3)


def sweep_png(points: pd.DataFrame, title: str) -> bytes:
    """PNG of val mAP against T (log x) and K; ``points``: one row per trial, columns T, K, val (float), best (bool).

    Agg on a figure of its own (no pyplot state), fixed size and dpi, no software or date in the metadata.
    """
    figure = new_figure(8, 3.2)
    axes = figure.subplots(1, 2, sharey=True)
    for ax, (column, label, log) in zip(axes, PANELS):
        panel(ax, points, column, label, log)
    axes[0].set_ylabel("val mAP (best_val_mAP)")
    figure.suptitle(title)
    figure.tight_layout()
    return png(figure)


def lines_png(curves: dict[str, pd.DataFrame], x_label: str, title: str, log_x: bool = False) -> bytes:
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
    return png(figure)


def heatmaps_png(panels: list[tuple[str, pd.DataFrame]], title: str) -> bytes:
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
    return png(figure)
