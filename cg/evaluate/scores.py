"""Turning embeddings or rankings into (objects x rooms) score matrices."""
from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F


def cosine_scores(queries: torch.Tensor, rooms: torch.Tensor) -> torch.Tensor:
    """Cosine similarity of every query to every room.

    Args: queries ``(N, D)``, rooms ``(R, D)``. Returns ``(N, R)`` float32.
    An all-zero row (GloVe has them) scores 0 against every room, i.e. a full tie.
    """
    q = F.normalize(queries.float(), dim=1, eps=1e-12)
    r = F.normalize(rooms.float(), dim=1, eps=1e-12)
    return q @ r.T


def mean_by_object(node_scores: torch.Tensor, node_object: torch.Tensor, n_objects: int) -> torch.Tensor:
    """Average the rows of nodes that belong to the same object (e.g. its images), as the paper does.

    Args: node_scores ``(n, R)``; node_object ``(n,)`` long in ``[0, n_objects)``.
    Returns ``(n_objects, R)``. Raises if an object has no node, since its scores would be undefined.
    """
    counts = torch.bincount(node_object, minlength=n_objects)
    if (counts == 0).any():
        missing = torch.nonzero(counts == 0).flatten().tolist()
        raise ValueError(f"objects {missing[:10]} have no node to score")
    total = torch.zeros(n_objects, node_scores.shape[1], dtype=node_scores.dtype)
    total.index_add_(0, node_object, node_scores)
    return total / counts[:, None].to(node_scores.dtype)


def ranking_scores(rankings: list[list[int]], n_rooms: int) -> np.ndarray:
    """Scores that reproduce given rankings: the room at position p gets ``n_rooms - p``.

    Args: rankings, per object a list of distinct room indices, best first; rooms missing from a
    list all score 0 (a tie below every ranked room). Returns ``(N, n_rooms)`` float.
    """
    scores = np.zeros((len(rankings), n_rooms))
    for row, ranking in enumerate(rankings):
        scores[row, ranking] = n_rooms - np.arange(len(ranking))
    return scores
