"""Where the training objects' room labels come from: the ``labels=`` axis.

``released``: the released ground truth (``all_obj_rel.npy``, what every metric scores against).
``housekeep_top``: the room of each object's best-scored receptacle in Housekeep's annotations (one room).
``housekeep_soft``: the annotations' positive soft room scores, normalised to a distribution.
``mixed``: ``(1 - w)`` the released one-hot room plus ``w`` those soft scores.

A source is asked for the labels of given objects only (a selection's known objects, never the test
objects), and the Housekeep sources read only those objects' columns of the annotations. Test objects
are always scored against the released ground truth.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from cg import data
from cg.errors import ConfigError
from cg.graph.soft_scores import best_room, soft_scores


def _annotations_of(names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """(ranks ``(n_recep, len(names), annotators)`` of just these objects, recep_room ``(n_recep,)``)."""
    notes, rooms = data.housekeep_annotations(), data.rooms()
    columns = [notes.objects.index(name) for name in names]
    return notes.ranks[:, columns, :], np.array([rooms.index(room) for room, _ in notes.receptacles])


@dataclass
class ReleasedLabels:
    """One-hot rows of the released ground-truth room."""

    hard = True

    def __call__(self, names: list[str], object_room: Tensor, n_rooms: int) -> Tensor:
        """``(len(names), R)`` targets; ``object_room (len(names),)`` the released rooms of these objects."""
        return torch.eye(n_rooms)[object_room]


@dataclass
class HousekeepTop:
    """One-hot rows of the room holding each object's highest positive-scored receptacle (the paper's rule)."""

    min_agreement: float | None = None
    hard = True

    def __call__(self, names: list[str], object_room: Tensor, n_rooms: int) -> Tensor:
        ranks, recep_room = _annotations_of(names)
        room = torch.as_tensor(best_room(ranks, recep_room, n_rooms, self.min_agreement))
        if (room < 0).any():  # no positive receptacle at all: nothing to learn from that object
            missing = [names[i] for i in torch.nonzero(room < 0).flatten().tolist()]
            raise ConfigError(f"labels=housekeep_top: objects {missing[:5]} have no positive annotation")
        return torch.eye(n_rooms)[room]


@dataclass
class HousekeepSoft:
    """Rows of the annotations' positive soft room scores (mean reciprocal rank per room), summing to 1."""

    min_agreement: float | None = None
    hard = False

    def __call__(self, names: list[str], object_room: Tensor, n_rooms: int) -> Tensor:
        return _soft_rooms(names, n_rooms, self.min_agreement, "housekeep_soft")


def _soft_rooms(names: list[str], n_rooms: int, min_agreement: float | None, option: str) -> Tensor:
    """``(len(names), R)`` positive soft room scores of the annotations, rows summing to 1; ``option`` names
    the labels= option in the error for an object no annotator placed."""
    ranks, recep_room = _annotations_of(names)
    pos, _ = soft_scores(ranks, recep_room, n_rooms, min_agreement)
    pos = torch.as_tensor(pos, dtype=torch.float32)
    total = pos.sum(dim=1, keepdim=True)
    if (total == 0).any():
        missing = [names[i] for i in torch.nonzero(total[:, 0] == 0).flatten().tolist()]
        raise ConfigError(f"labels={option}: objects {missing[:5]} have no positive annotation")
    return pos / total


@dataclass
class MixedLabels:
    """``(1 - housekeep_weight)`` the released one-hot room plus ``housekeep_weight`` the annotations' soft room
    scores (:class:`HousekeepSoft`): for a weight below 0.5 the released room stays the most likely, and the
    other rooms annotators chose get some of the mass."""

    housekeep_weight: float = 0.25
    min_agreement: float | None = None
    hard = False

    def __call__(self, names: list[str], object_room: Tensor, n_rooms: int) -> Tensor:
        soft = _soft_rooms(names, n_rooms, self.min_agreement, "mixed")
        released = ReleasedLabels()(names, object_room, n_rooms)
        return (1 - self.housekeep_weight) * released + self.housekeep_weight * soft
