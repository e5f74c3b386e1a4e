"""The sweep figure: val mAP of every trial against T and K, as deterministic PNG bytes."""
from __future__ import annotations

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
