"""Object-room soft scores from Housekeep receptacle rankings (paper Sec. III, "Knowledge Graph").

Housekeep gives, for every (receptacle, object) pair, one rank per annotator:

* ``r > 0`` - the receptacle is a correct place for the object (1 = strongest);
* ``r < 0`` - the object is found misplaced there (``|r|`` = 1 strongest);
* ``r == 0`` - implausible either way.

Shapes used throughout: ``ranks (n_recep, n_objects, n_annotators)`` int,
``recep_room (n_recep,)`` int room index in ``0..n_rooms-1``. All functions are
pure numpy and never mutate their inputs.
"""
from __future__ import annotations

import numpy as np


def _check(ranks: np.ndarray, recep_room: np.ndarray, n_rooms: int) -> tuple[np.ndarray, np.ndarray]:
    ranks = np.asarray(ranks)
    recep_room = np.asarray(recep_room)
    if ranks.ndim != 3 or ranks.shape[2] < 1:
        raise ValueError(f"ranks must be (n_recep, n_objects, n_annotators>=1), got {ranks.shape}")
    if not np.issubdtype(ranks.dtype, np.integer):
        raise ValueError(f"ranks must be integers, got {ranks.dtype}")
    if recep_room.shape != (ranks.shape[0],):
        raise ValueError(f"recep_room {recep_room.shape} must be ({ranks.shape[0]},)")
    if n_rooms < 1:
        raise ValueError(f"n_rooms must be >= 1, got {n_rooms}")
    if recep_room.size and (recep_room.min() < 0 or recep_room.max() >= n_rooms):
        raise ValueError(f"recep_room values must lie in 0..{n_rooms - 1}")
    return ranks, recep_room.astype(np.int64)


def _reciprocal(ranks: np.ndarray, positive: bool) -> np.ndarray:
    """Per-annotator reciprocal rank of one sign: ``(n_recep, n_objects, n_annotators)`` float."""
    chosen = ranks > 0 if positive else ranks < 0
    # np.where evaluates both branches, so divide by a safe denominator to avoid 1/0 warnings
    safe = np.where(chosen, np.abs(ranks), 1)
    return np.where(chosen, 1.0 / safe, 0.0)


def agreement_mask(ranks: np.ndarray, min_agreement: float) -> np.ndarray:
    """Which (receptacle, object) pairs the annotators agree on.

    Agreement is the fraction of annotators whose rank has the majority sign
    (+, - or 0). Args: ranks ``(n_recep, n_objects, n_annotators)`` int;
    min_agreement in (0, 1]. Returns: ``(n_recep, n_objects)`` bool, True where
    the agreement is ``>= min_agreement``.
    """
    if not 0.0 < min_agreement <= 1.0:
        raise ValueError(f"min_agreement must be in (0, 1], got {min_agreement}")
    signs = np.sign(ranks)
    votes = np.stack([(signs == s).sum(axis=2) for s in (-1, 0, 1)])
    return votes.max(axis=0) / ranks.shape[2] >= min_agreement


def receptacle_scores(ranks: np.ndarray, min_agreement: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Mean over annotators of the positive and negative reciprocal ranks.

    Args: ranks ``(n_recep, n_objects, n_annotators)`` int; min_agreement as in
    :func:`soft_scores`. Returns: ``(pos, neg)``, each ``(n_recep, n_objects)``
    float64 and non-negative; pairs failing the agreement filter are 0 in both.
    """
    ranks = np.asarray(ranks)
    pos = _reciprocal(ranks, positive=True).mean(axis=2)
    neg = _reciprocal(ranks, positive=False).mean(axis=2)
    if min_agreement is not None:
        keep = agreement_mask(ranks, min_agreement)
        pos, neg = pos * keep, neg * keep
    return pos, neg


def _room_mean(per_recep: np.ndarray, recep_room: np.ndarray, n_rooms: int) -> np.ndarray:
    """Mean of ``(n_recep, n_objects)`` rows within each room -> ``(n_objects, n_rooms)``; empty rooms are 0."""
    one_hot = np.zeros((per_recep.shape[0], n_rooms))
    one_hot[np.arange(per_recep.shape[0]), recep_room] = 1.0
    sums = per_recep.T @ one_hot
    counts = one_hot.sum(axis=0)
    return np.divide(sums, counts, out=np.zeros_like(sums), where=counts > 0)


def soft_scores(
    ranks: np.ndarray,
    recep_room: np.ndarray,
    n_rooms: int,
    min_agreement: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Positive and negative object-room soft scores.

    ``pos[o, room]`` = mean over the room's receptacles of the mean over
    annotators of ``1/r`` (``r > 0``, else 0). ``neg[o, room]`` is the same
    with ``1/|r|`` for ``r < 0`` and is returned as a NON-negative magnitude:
    the edge builder decides its sign.

    Agreement filter: when ``min_agreement`` is set, a (receptacle, object)
    pair contributes only if the fraction of annotators agreeing on the
    majority sign (+, -, 0) is ``>= min_agreement``; a failing pair contributes
    0 but still counts in the room's receptacle count, so filtering only ever
    lowers a score. Rooms without receptacles score 0.

    Args: ranks ``(n_recep, n_objects, n_annotators)`` int; recep_room
    ``(n_recep,)`` int; n_rooms R. Returns: ``(pos, neg)``, each
    ``(n_objects, R)`` float64 with values in [0, 1].
    """
    ranks, recep_room = _check(ranks, recep_room, n_rooms)
    pos, neg = receptacle_scores(ranks, min_agreement)
    return _room_mean(pos, recep_room, n_rooms), _room_mean(neg, recep_room, n_rooms)


def best_room(
    ranks: np.ndarray,
    recep_room: np.ndarray,
    n_rooms: int,
    min_agreement: float | None = None,
) -> np.ndarray:
    """Room of each object's highest positive-scored receptacle (the paper's GT rule).

    A receptacle's score is its mean positive reciprocal rank over annotators
    (after the optional agreement filter of :func:`soft_scores`). Ties between
    rooms go to the lowest room index. Args as :func:`soft_scores`. Returns:
    ``(n_objects,)`` int64 room index, ``-1`` where no receptacle scores above 0.
    """
    ranks, recep_room = _check(ranks, recep_room, n_rooms)
    pos, _ = receptacle_scores(ranks, min_agreement)
    room_max = np.zeros((n_rooms, ranks.shape[1]))
    np.maximum.at(room_max, recep_room, pos)
    # argmax returns the first maximum, i.e. the lowest room index among ties
    best = room_max.argmax(axis=0)
    return np.where(room_max.max(axis=0) > 0, best, -1).astype(np.int64)


def agreement_with(best: np.ndarray, truth_room: np.ndarray) -> dict[str, int | float]:
    """Compare annotation-derived best rooms with a released ground truth.

    Args: best ``(n_objects,)`` int from :func:`best_room` (-1 = no positive
    receptacle); truth_room ``(n_objects,)`` int. Returns a dict with counts
    ``n``, ``agree``, ``disagree`` (has a positive room, but another one) and
    ``no_positive`` (``agree + disagree + no_positive == n``), ``fraction`` =
    agree / n and ``fraction_with_positive`` = agree / (agree + disagree)
    (both 0.0 when their denominator is 0).
    """
    best = np.asarray(best)
    truth_room = np.asarray(truth_room)
    if best.ndim != 1 or best.shape != truth_room.shape:
        raise ValueError(f"best {best.shape} and truth_room {truth_room.shape} must be the same (n_objects,) shape")
    has_positive = best >= 0
    n = int(best.size)
    agree = int((has_positive & (best == truth_room)).sum())
    no_positive = int((~has_positive).sum())
    disagree = n - agree - no_positive
    return {
        "n": n,
        "agree": agree,
        "disagree": disagree,
        "no_positive": no_positive,
        "fraction": agree / n if n else 0.0,
        "fraction_with_positive": agree / (agree + disagree) if agree + disagree else 0.0,
    }
