"""The knowledge graph's five edge types (paper Sec. III, "Knowledge Graph").

Node layout: object nodes ``0..n-1`` (image or text nodes; ``node_object (n,)``
gives each one's object index) followed by the ``R`` room nodes ``n..n+R-1``.
Edge types (``etype`` values), each undirected edge stored in both directions
except self edges:

1. ``self``          every node, ``weight``;
2. ``same_object``   different nodes of one object, ``weight``;
3. ``same_room``     nodes of different objects sharing a GT room, U(low, high)
   per unordered pair (symmetric) or a constant;
4. ``correct_room``  object node <-> its GT room, positive soft score (or 1);
5. ``wrong_room``    object node <-> every other room, MINUS the negative soft
   score (or -1), i.e. a negative weight, as the released code has it.

GCN normalisation cannot take negative weights: pass the table through
:func:`resolve_negative_weights` and :func:`validate_weights` first. The options of each type
(``EdgeSpec``, ``conf/edges``) are in :mod:`cg.graph.spec`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

from cg.errors import ConfigError
from cg.graph.cliques import Clique, same_room_pairs
from cg.graph.spec import NEGATIVE_POLICIES, EdgeSpec, SameRoomEdges

ETYPE_NAMES = ("self", "same_object", "same_room", "correct_room", "wrong_room")
@dataclass
class EdgeTable:
    """Directed edges: ``src, dst (E,)`` long, ``weight (E,)`` float32, ``etype (E,)`` long in 1..5."""

    src: Tensor
    dst: Tensor
    weight: Tensor
    etype: Tensor

    def __post_init__(self) -> None:
        shapes = {t.shape for t in (self.src, self.dst, self.weight, self.etype)}
        if len(shapes) != 1 or self.src.dim() != 1:
            raise ValueError(f"src, dst, weight, etype must share one (E,) shape, got {sorted(shapes)}")
        if self.weight.dtype != torch.float32:
            raise ValueError(f"weight must be float32, got {self.weight.dtype}")

    def __len__(self) -> int:
        return int(self.src.numel())

    @property
    def edge_index(self) -> Tensor:
        """``(2, E)`` long, the layout torch_geometric expects."""
        return torch.stack([self.src, self.dst])

    def counts(self) -> dict[str, int]:
        """Edge count per type name (every type listed, 0 if absent)."""
        per_type = torch.bincount(self.etype, minlength=len(ETYPE_NAMES) + 1)
        return {name: int(per_type[i + 1]) for i, name in enumerate(ETYPE_NAMES)}

    def subset(self, keep: Tensor) -> EdgeTable:
        """Edges where the ``(E,)`` bool mask ``keep`` is True."""
        return EdgeTable(self.src[keep], self.dst[keep], self.weight[keep], self.etype[keep])

    @staticmethod
    def cat(tables: list[EdgeTable]) -> EdgeTable:
        """Concatenate tables in order."""
        return EdgeTable(*(torch.cat([getattr(t, f) for t in tables]) for f in ("src", "dst", "weight", "etype")))


def _table(src: Tensor, dst: Tensor, weight: Tensor, etype: int, both_ways: bool) -> EdgeTable:
    weight = weight.to(torch.float32)
    if both_ways:
        src, dst, weight = torch.cat([src, dst]), torch.cat([dst, src]), torch.cat([weight, weight])
    return EdgeTable(src.long(), dst.long(), weight, torch.full_like(src, etype, dtype=torch.long))


def self_edges_only(n_nodes: int, weight: float = 1.0) -> EdgeTable:
    """Type-1 edges only, for graphs of inference (test) nodes: ``n_nodes`` edges ``i -> i``."""
    nodes = torch.arange(n_nodes)
    return _table(nodes, nodes, torch.full((n_nodes,), weight), 1, both_ways=False)


def _pairs_within(groups: Tensor) -> tuple[Tensor, Tensor]:
    """Unordered pairs ``(i, j)``, ``i < j``, of positions sharing a group; each ``(P,)`` long.

    Loops over groups only; pairs inside a group come from one triu_indices call.
    """
    firsts, seconds = [], []
    for g in torch.unique(groups):
        members = torch.nonzero(groups == g).flatten()
        a, b = torch.triu_indices(len(members), len(members), offset=1)
        firsts.append(members[a])
        seconds.append(members[b])
    empty = torch.empty(0, dtype=torch.long)
    return (torch.cat(firsts), torch.cat(seconds)) if firsts else (empty, empty)


def _same_room(node_room: Tensor, node_object: Tensor, opts: SameRoomEdges, generator: torch.Generator,
               min_clique: int | None) -> tuple[EdgeTable, list[Clique]]:
    """Type 3 as a table, except rooms of ``min_clique`` or more nodes, which come as cliques."""

    def draw(count: int) -> Tensor:
        if opts.mode == "uniform_random":
            return opts.low + (opts.high - opts.low) * torch.rand(count, generator=generator)
        return torch.full((count,), opts.value)

    i, j, weight, cliques = same_room_pairs(node_room, node_object, draw, min_clique)
    return _table(i, j, weight, 3, both_ways=True), cliques


def _room_edges(
    node_object: Tensor, node_room: Tensor, n_rooms: int, pos: Tensor, neg: Tensor, spec: EdgeSpec
) -> list[EdgeTable]:
    n = len(node_object)
    nodes = torch.arange(n)
    tables = []
    if spec.correct_room.enabled:
        score = pos[node_object, node_room]
        weight = torch.ones(n) if spec.correct_room.binary else score
        tables.append(_table(nodes, n + node_room, weight, 4, both_ways=True))
    if spec.wrong_room.enabled:
        wrong = torch.ones(n, n_rooms, dtype=torch.bool)
        wrong[nodes, node_room] = False
        node, room = torch.nonzero(wrong, as_tuple=True)
        weight = -torch.ones(len(node)) if spec.wrong_room.binary else -neg[node_object[node], room]
        tables.append(_table(node, n + room, weight, 5, both_ways=True))
    return tables


def _check_inputs(node_object: Tensor, object_room: Tensor, n_rooms: int, pos: Tensor, neg: Tensor) -> None:
    n_objects = len(object_room)
    if node_object.dim() != 1 or object_room.dim() != 1:
        raise ValueError("node_object and object_room must be 1-D")
    if node_object.numel() and (node_object.min() < 0 or node_object.max() >= n_objects):
        raise ValueError(f"node_object values must lie in 0..{n_objects - 1}")
    if object_room.numel() and (object_room.min() < 0 or object_room.max() >= n_rooms):
        raise ValueError(f"object_room values must lie in 0..{n_rooms - 1}")
    for name, score in (("pos_score", pos), ("neg_score", neg)):
        if score.shape != (n_objects, n_rooms):
            raise ValueError(f"{name} {tuple(score.shape)} must be (n_objects, n_rooms) = ({n_objects}, {n_rooms})")
        if not torch.isfinite(score).all():
            raise ValueError(f"{name} contains NaN or inf")
    if (neg < 0).any():
        raise ValueError("neg_score must hold non-negative magnitudes; the wrong-room edges negate it")


def build_edges(
    node_object: Tensor,
    object_room: Tensor,
    n_rooms: int,
    pos_score: Tensor,
    neg_score: Tensor,
    spec: EdgeSpec,
    generator: torch.Generator,
) -> EdgeTable:
    """Build every enabled edge type over ``n + R`` nodes.

    Args: node_object ``(n,)`` long object index of each object node;
    object_room ``(n_objects,)`` long GT room; n_rooms R; pos_score and
    neg_score ``(n_objects, R)`` non-negative soft scores (array-likes are
    converted); spec the options; generator draws the type-3 weights.
    Returns: an :class:`EdgeTable` ordered by type (1..5). Zero-weight edges
    (a soft score of 0) are kept so the structure does not depend on scores.
    """
    return build_edges_and_cliques(node_object, object_room, n_rooms, pos_score, neg_score, spec, generator)[0]


def build_edges_and_cliques(
    node_object: Tensor, object_room: Tensor, n_rooms: int, pos_score: Tensor, neg_score: Tensor, spec: EdgeSpec,
    generator: torch.Generator, min_clique: int | None = None,
) -> tuple[EdgeTable, list[Clique]]:
    """:func:`build_edges`, except that the type-3 edges of each room with ``min_clique`` or more nodes come
    as a dense :class:`Clique` instead of in the table (at 150 images per object ~100 M edges).
    Cliques are only made for weights that need no :func:`resolve_negative_weights` (finite, >= 0);
    ``min_clique=None``: none."""
    node_object = torch.as_tensor(node_object, dtype=torch.long)
    object_room = torch.as_tensor(object_room, dtype=torch.long)
    pos = torch.as_tensor(pos_score, dtype=torch.float32)
    neg = torch.as_tensor(neg_score, dtype=torch.float32)
    _check_inputs(node_object, object_room, n_rooms, pos, neg)
    n = len(node_object)
    node_room = object_room[node_object]
    tables, cliques = [], []
    if spec.self_edges.enabled:
        tables.append(self_edges_only(n + n_rooms, spec.self_edges.weight))
    if spec.same_object.enabled:
        i, j = _pairs_within(node_object)
        tables.append(_table(i, j, torch.full((len(i),), spec.same_object.weight), 2, both_ways=True))
    if spec.same_room.enabled:
        opts = spec.same_room
        bounds = (opts.low, opts.high) if opts.mode == "uniform_random" else (opts.value,)
        safe = all(math.isfinite(b) and b >= 0 for b in bounds)
        table, cliques = _same_room(node_room, node_object, opts, generator, min_clique if safe else None)
        tables.append(table)
    tables.extend(_room_edges(node_object, node_room, n_rooms, pos, neg, spec))
    return (EdgeTable.cat(tables) if tables else self_edges_only(0)), cliques


def _per_type(mask: Tensor, etype: Tensor) -> dict[str, int]:
    counts = torch.bincount(etype[mask], minlength=len(ETYPE_NAMES) + 1)
    return {name: int(counts[i + 1]) for i, name in enumerate(ETYPE_NAMES) if counts[i + 1] > 0}


def resolve_negative_weights(table: EdgeTable, policy: str) -> EdgeTable:
    """Make weights GCN-safe: "clamp" to 0 (the released model), "abs", "drop" the edges, or "error".

    Returns a new table; "error" raises ValueError with the negative count per type.
    """
    if policy not in NEGATIVE_POLICIES:
        raise ValueError(f"policy must be one of {NEGATIVE_POLICIES}, got {policy!r}")
    negative = table.weight < 0
    if policy == "error" and negative.any():
        raise ConfigError(f"edges.negative_weights=error: the graph has {int(negative.sum())} negative edge weights "
                          f"(by type: {_per_type(negative, table.etype)}); expected none, or choose clamp, abs or drop")
    if policy == "drop":
        return table.subset(~negative)
    if policy == "clamp":
        weight = table.weight.clamp(min=0)
    elif policy == "abs":
        weight = table.weight.abs()
    else:
        weight = table.weight.clone()
    return EdgeTable(table.src, table.dst, weight, table.etype)


def validate_weights(table: EdgeTable) -> None:
    """Raise ValueError if any weight is NaN, inf or negative, with counts per type."""
    problems = {
        "NaN": torch.isnan(table.weight),
        "inf": torch.isinf(table.weight),
        "negative": table.weight < 0,
    }
    found = {kind: _per_type(mask, table.etype) for kind, mask in problems.items() if mask.any()}
    if found:
        raise ValueError(f"invalid edge weights (count per type): {found}")
