"""Ranking metrics over an (objects x rooms) score matrix.

Every function is pure: it takes a score matrix ``scores`` of shape ``(N, R)``
(higher = more likely) and a boolean ground-truth matrix ``truth`` of the same
shape, and returns numbers; nothing here prints or logs.

Tie policy
----------
Equal scores are common (183 GloVe object rows are all zeros), so every
rank-based metric states how a tie is broken:

* ``average_precision`` follows scikit-learn's ``average_precision_score``:
  tied scores share one threshold, so a positive tied with ``t - 1`` negatives
  is counted as if it came last among them.
* ``hit_at_k`` and ``reciprocal_rank`` take ``ties``:
  ``"expected"`` (default) - the expectation over a uniformly random order of
  the tied rooms; ``"pessimistic"`` - the truth comes after every room it ties
  with; ``"optimistic"`` - before every one; ``"index"`` - ties resolved by
  room order (what a stable ``argsort`` of the negated scores does).
"""
from __future__ import annotations

import numpy as np

TIE_POLICIES = ("expected", "pessimistic", "optimistic", "index")


def _check(scores: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    scores = np.asarray(scores, dtype=np.float64)
    truth = np.asarray(truth, dtype=bool)
    if scores.ndim != 2 or scores.shape != truth.shape:
        raise ValueError(f"scores {scores.shape} and truth {truth.shape} must be the same (N, R) shape")
    if not np.isfinite(scores).all():
        raise ValueError("scores contain NaN or inf")
    if not truth.any(axis=1).all():
        raise ValueError(f"rows {np.flatnonzero(~truth.any(axis=1)).tolist()} of truth have no positive room")
    return scores, truth


def average_precision(scores: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Per-row average precision, as scikit-learn defines it.

    Args: scores ``(N, R)`` float; truth ``(N, R)`` bool, at least one True per row.
    Returns: ``(N,)`` float in (0, 1].
    """
    scores, truth = _check(scores, truth)
    # at_least[n, i, j]: room j scores >= room i for object n (the threshold of room i)
    at_least = scores[:, None, :] >= scores[:, :, None]
    retrieved = at_least.sum(axis=2)
    relevant = (at_least & truth[:, None, :]).sum(axis=2)
    precision = relevant / retrieved
    return (precision * truth).sum(axis=1) / truth.sum(axis=1)


def mean_average_precision(scores: np.ndarray, truth: np.ndarray) -> float:
    """The mean of :func:`average_precision` over rows."""
    return float(average_precision(scores, truth).mean())


def truth_ranks(scores: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rank bounds of the single true room of each row.

    Args: scores ``(N, R)``; truth ``(N, R)`` with exactly one True per row.
    Returns: ``(greater, tied)``, each ``(N,)`` int: rooms scoring strictly more
    than the truth, and rooms scoring equal to it (the truth included, so >= 1).
    """
    scores, truth = _check(scores, truth)
    if (truth.sum(axis=1) != 1).any():
        raise ValueError("rank metrics need exactly one true room per row")
    true_score = scores[truth][:, None]
    return (scores > true_score).sum(axis=1), (scores == true_score).sum(axis=1)


def _index_rank(scores: np.ndarray, truth: np.ndarray) -> np.ndarray:
    order = np.argsort(-np.asarray(scores, dtype=np.float64), axis=1, kind="stable")
    return np.argmax(np.take_along_axis(np.asarray(truth, bool), order, axis=1), axis=1) + 1


def hit_at_k(scores: np.ndarray, truth: np.ndarray, k: int, ties: str = "expected") -> np.ndarray:
    """Per-row hit (1 if the true room is among the top ``k``), ``(N,)`` float in [0, 1]."""
    greater, tied = truth_ranks(scores, truth)
    if ties == "expected":
        return np.clip((k - greater) / tied, 0.0, 1.0)
    return (_rank(scores, truth, greater, tied, ties) <= k).astype(np.float64)


def reciprocal_rank(scores: np.ndarray, truth: np.ndarray, ties: str = "expected") -> np.ndarray:
    """Per-row 1 / rank of the true room, ``(N,)`` float in (0, 1]."""
    greater, tied = truth_ranks(scores, truth)
    if ties == "expected":
        # mean of 1/r over the tied positions greater+1 .. greater+tied
        harmonic = np.concatenate([[0.0], np.cumsum(1.0 / np.arange(1, scores.shape[1] + 1))])
        return (harmonic[greater + tied] - harmonic[greater]) / tied
    return 1.0 / _rank(scores, truth, greater, tied, ties)


def _rank(scores, truth, greater, tied, ties: str) -> np.ndarray:
    if ties == "pessimistic":
        return greater + tied
    if ties == "optimistic":
        return greater + 1
    if ties == "index":
        return _index_rank(scores, truth)
    raise ValueError(f"ties={ties!r}; expected one of {TIE_POLICIES}")


def confusion(scores: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Counts of (true room, top-1 room), ``(R, R)`` int; ties go to the lower room index."""
    scores, truth = _check(scores, truth)
    n_rooms = scores.shape[1]
    true_room = np.argmax(truth, axis=1)
    predicted = np.argmax(scores, axis=1)
    return np.bincount(true_room * n_rooms + predicted, minlength=n_rooms * n_rooms).reshape(n_rooms, n_rooms)


def summarize(scores: np.ndarray, truth: np.ndarray, ties: str = "expected") -> dict[str, float]:
    """The headline numbers of a score matrix: mAP, Hit@1/3/5 and MRR (means over rows), and the row count."""
    return {
        "mAP": mean_average_precision(scores, truth),
        **{f"hit{k}": float(hit_at_k(scores, truth, k, ties).mean()) for k in (1, 3, 5)},
        "mrr": float(reciprocal_rank(scores, truth, ties).mean()),
        "n_objects": float(len(scores)),
    }
