"""Confusion of the top-1 room, read back from each run's ``test_confusion.csv`` artifact and summed over seeds."""
from __future__ import annotations

import pandas as pd

from cg.evaluate.figures import confusions_figure, png
from cg.report.per_object import artifact_csv

ARTIFACT = "test_confusion.csv"


def run_confusion(artifact_uri: str) -> pd.DataFrame | None:
    """``(R, R)`` counts of one run (rows the true room, columns the top-1 room); None without the artifact."""
    return artifact_csv(artifact_uri, ARTIFACT, index_col=0)


def summed(runs: pd.DataFrame) -> tuple[pd.DataFrame | None, int]:
    """(the counts of ``runs`` (seeds) added cell by cell, rooms in the order of the first of ``runs`` with the
    artifact, then the others' by name; how many had it). Rooms a run lacks count 0 there."""
    found = [c for c in map(run_confusion, runs["artifact_uri"]) if c is not None] if not runs.empty else []
    if not found:
        return None, 0
    total = found[0]
    for other in found[1:]:
        total = total.add(other, fill_value=0)
    rooms = list(found[0].index) + sorted(set(total.index) - set(found[0].index))
    return total.reindex(index=rooms, columns=rooms, fill_value=0), len(found)


def confusions_png(cells: list[tuple[str, pd.DataFrame]]) -> tuple[bytes | None, list[str]]:
    """(one PNG of a heatmap per ``(label, runs)`` whose runs logged a confusion matrix, or None; the labels
    drawn, each with its number of runs)."""
    panels = []
    for label, runs in cells:
        total, n = summed(runs)
        if total is not None:
            panels.append((f"{label} (n={n})", total))
    return (png(confusions_figure(panels)) if panels else None), [title for title, _ in panels]
