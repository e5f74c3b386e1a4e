"""Figures of one evaluation (the confusion heatmap), drawn without pyplot's global state, and the PNG bytes of
any figure: fixed size and dpi, no software or date in the metadata, so the same data gives the same bytes."""
from __future__ import annotations

import io

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure


def new_figure(width: float, height: float) -> Figure:
    figure = Figure(figsize=(width, height), dpi=100)
    FigureCanvasAgg(figure)
    return figure


def png(figure: Figure) -> bytes:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", metadata={"Software": None})
    return buffer.getvalue()


def confusion_figure(confusion: pd.DataFrame, title: str) -> Figure:
    """Heatmap of ``confusion`` ``(R, R)``: rows the true room, columns the top-1 room, each cell its count
    (row-normalised colours, so rooms with few objects read as clearly as the big ones)."""
    return confusions_figure([(title, confusion)])


def confusions_figure(panels: list[tuple[str, pd.DataFrame]]) -> Figure:
    """One :func:`confusion_figure` heatmap per ``(title, (R, R) counts)``, side by side, one colour bar."""
    figure = new_figure(1 + 7 * len(panels), 7)
    *axes, bar = figure.subplots(1, len(panels) + 1, width_ratios=[1] * len(panels) + [0.04])
    for ax, (title, confusion) in zip(axes, panels):
        image = _heatmap(ax, confusion)
        ax.set_title(title, fontsize=9 if len(panels) > 1 else None)
    figure.colorbar(image, cax=bar, label="share of the true room's objects")
    figure.tight_layout()
    return figure


def _heatmap(ax, confusion: pd.DataFrame):
    counts = confusion.to_numpy()
    share = counts / np.maximum(counts.sum(axis=1, keepdims=True), 1)
    image = ax.imshow(share, cmap="Blues", vmin=0, vmax=1)
    ax.set_xticks(range(len(confusion.columns)), [str(c) for c in confusion.columns], rotation=70, ha="right",
                  fontsize=7)
    ax.set_yticks(range(len(confusion.index)), [str(r) for r in confusion.index], fontsize=7)
    for (row, column), count in np.ndenumerate(counts):
        if count:
            ax.text(column, row, f"{count:g}", ha="center", va="center", fontsize=6,
                    color="white" if share[row, column] > 0.5 else "black")
    ax.set_xlabel("top-1 room")
    ax.set_ylabel("true room")
    return image
