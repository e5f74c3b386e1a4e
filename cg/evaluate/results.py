"""One evaluation: headline metrics plus the per-object tables that become run artifacts."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from cg.evaluate import metrics


@dataclass
class Evaluation:
    """Metrics of one score matrix over ``objects`` x ``rooms``."""

    metrics: dict[str, float]
    per_object: pd.DataFrame
    ranked: str  # "object: room, [true room], ..." lines, best room first
    confusion: pd.DataFrame
    notes: list[str] = field(default_factory=list)


def evaluate(
    scores: np.ndarray, truth: np.ndarray, objects: list[str], rooms: list[str],
    ties: str = "expected", notes: list[str] | None = None,
) -> Evaluation:
    """Score an ``(N, R)`` matrix against an ``(N, R)`` boolean truth with one true room per row."""
    scores = np.asarray(scores, dtype=np.float64)
    truth = np.asarray(truth, dtype=bool)
    # a stable sort of the negated scores breaks ties by room order, the same rule as confusion()
    order = np.argsort(-scores, axis=1, kind="stable")
    greater, tied = metrics.truth_ranks(scores, truth)
    per_object = pd.DataFrame({
        "object": objects,
        "true_room": [rooms[i] for i in truth.argmax(axis=1)],
        "top_room": [rooms[row[0]] for row in order],
        "ap": metrics.average_precision(scores, truth),
        "rank_best": greater + 1,
        "rank_worst": greater + tied,
        **{f"hit{k}": metrics.hit_at_k(scores, truth, k, ties) for k in (1, 3, 5)},
        "rr": metrics.reciprocal_rank(scores, truth, ties),
    })
    ranked = "\n".join(f"{o}: " + ", ".join(f"[{rooms[i]}]" if truth[n, i] else rooms[i] for i in row)
                       for n, (o, row) in enumerate(zip(objects, order)))
    confusion = pd.DataFrame(metrics.confusion(scores, truth), index=rooms, columns=rooms)
    summary = metrics.summarize(scores, truth, ties)
    # every tie policy's Hit@k is logged too, so a report can show how much the policy matters
    for policy in metrics.TIE_POLICIES:
        summary.update({f"hit{k}_{policy}": float(metrics.hit_at_k(scores, truth, k, policy).mean()) for k in (1, 3, 5)})
    return Evaluation(summary, per_object, ranked + "\n", confusion, list(notes or []))
