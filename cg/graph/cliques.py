"""Same-room edges (type 3) as dense per-room matrices instead of pair lists.

Every pair of different objects' nodes in one room is an edge, so a room of ``m`` nodes holds ~``m^2``
of them: at 150 images per object ~100 M edges, which as an edge list (and its COO and CSR copies)
took over 20 GB, while the same weights as one dense ``(m, m)`` matrix per room take ~0.4 GB and are
what :class:`cg.graph.blocks.BlockAdjacency` multiplies with anyway.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch
from torch import Tensor


@dataclass(frozen=True)
class Clique:
    """The type-3 edges of one room as a dense matrix: ``members (m,)`` node ids, ascending, and
    ``weight (m, m)`` symmetric float32, ``weight[a, b]`` the edge between ``members[a]`` and
    ``members[b]`` (0 on the diagonal and between nodes of one object); ``pairs``: its unordered edges."""

    members: Tensor
    weight: Tensor
    pairs: int


def same_room_pairs(node_room: Tensor, node_object: Tensor, draw: Callable[[int], Tensor],
                    min_clique: int | None) -> tuple[Tensor, Tensor, Tensor, list[Clique]]:
    """The unordered pairs ``i < j`` of nodes of different objects in one room, rooms in ascending order and
    row-major within a room, and their weights ``draw(count)`` (called once per room, in that order: for a
    sequential generator the same stream as one draw over every pair). A room of at least ``min_clique``
    nodes (``None``: no room) comes back as a :class:`Clique`; the others as ``i, j, weight (P,)``.

    ``node_room, node_object (n,)`` long."""
    firsts, seconds, weights, cliques = [], [], [], []
    for g in torch.unique(node_room):
        members = torch.nonzero(node_room == g).flatten()
        objects = node_object[members]
        pairs = torch.ones(len(members), len(members), dtype=torch.bool).triu_(1) & (objects[:, None] != objects[None, :])
        weight = draw(int(pairs.sum()))
        if min_clique is not None and len(members) >= min_clique:
            upper = torch.zeros(pairs.shape, dtype=torch.float32)
            upper[pairs] = weight  # boolean-mask assignment fills row-major: the pairs' order
            cliques.append(Clique(members, upper + upper.T, len(weight)))  # x + 0 is exact: exactly symmetric
        else:
            a, b = pairs.nonzero(as_tuple=True)
            firsts.append(members[a])
            seconds.append(members[b])
            weights.append(weight)
    if not firsts:
        empty = torch.empty(0, dtype=torch.long)
        return empty, empty, torch.empty(0), cliques
    return torch.cat(firsts), torch.cat(seconds), torch.cat(weights), cliques
