"""Edge construction: the five types, their weights, symmetry, options and negative-weight policies."""
from __future__ import annotations

import pytest
import torch

from cg.graph.edges import (
    EdgeSpec,
    EdgeTable,
    SameRoomEdges,
    build_edges,
    resolve_negative_weights,
    self_edges_only,
    validate_weights,
)

# 3 objects (GT rooms 0, 0, 1) over 5 object nodes; room 2 has no objects; room nodes are 5, 6, 7
NODE_OBJECT = torch.tensor([0, 0, 1, 2, 2])
OBJECT_ROOM = torch.tensor([0, 0, 1])
POS = torch.tensor([[0.9, 0.1, 0.0], [0.8, 0.2, 0.1], [0.0, 0.7, 0.3]])
NEG = torch.tensor([[0.0, 0.4, 0.5], [0.1, 0.3, 0.0], [0.6, 0.0, 0.25]])


def _build(spec: EdgeSpec | None = None, seed: int = 0) -> EdgeTable:
    gen = torch.Generator().manual_seed(seed)
    return build_edges(NODE_OBJECT, OBJECT_ROOM, 3, POS, NEG, spec or EdgeSpec(), gen)


def _of_type(table: EdgeTable, etype: int) -> dict[tuple[int, int], float]:
    keep = table.etype == etype
    return {(int(s), int(d)): float(w) for s, d, w in zip(table.src[keep], table.dst[keep], table.weight[keep])}


def test_counts_and_dtypes() -> None:
    table = _build()
    assert table.counts() == {"self": 8, "same_object": 4, "same_room": 4, "correct_room": 10, "wrong_room": 20}
    assert len(table) == 46 and table.edge_index.shape == (2, 46)
    assert table.src.dtype == table.dst.dtype == table.etype.dtype == torch.long
    assert table.weight.dtype == torch.float32
    pairs = set(zip(table.src.tolist(), table.dst.tolist()))
    assert len(pairs) == 46  # no edge appears twice


def test_each_type_connects_the_right_nodes() -> None:
    table = _build()
    assert _of_type(table, 1) == {(i, i): 1.0 for i in range(8)}
    assert _of_type(table, 2) == {(0, 1): 1.0, (1, 0): 1.0, (3, 4): 1.0, (4, 3): 1.0}
    assert set(_of_type(table, 3)) == {(0, 2), (2, 0), (1, 2), (2, 1)}
    correct = _of_type(table, 4)
    expected = {0: (5, 0.9), 1: (5, 0.9), 2: (5, 0.8), 3: (6, 0.7), 4: (6, 0.7)}
    for node, (room, weight) in expected.items():
        assert correct[(node, room)] == pytest.approx(weight) == correct[(room, node)]
    wrong = _of_type(table, 5)
    assert wrong[(0, 6)] == pytest.approx(-0.4) and wrong[(7, 0)] == pytest.approx(-0.5)
    assert wrong[(3, 5)] == pytest.approx(-0.6) and wrong[(4, 7)] == pytest.approx(-0.25)
    assert all((node, 5) not in wrong for node in (0, 1, 2))


def test_same_room_weights_uniform_symmetric_and_seeded() -> None:
    same_room = _of_type(_build(), 3)
    assert all(0.5 <= w <= 0.7 for w in same_room.values())
    assert all(w == same_room[(d, s)] for (s, d), w in same_room.items())
    assert same_room == _of_type(_build(seed=0), 3)
    assert same_room != _of_type(_build(seed=1), 3)


def test_options_constant_binary_disabled() -> None:
    spec = EdgeSpec()
    spec.same_room = SameRoomEdges(mode="constant", value=0.55)
    spec.correct_room.binary = True
    spec.wrong_room.binary = True
    spec.self_edges.weight = 2.0
    table = _build(spec)
    assert set(_of_type(table, 3).values()) == {torch.tensor(0.55).item()}
    assert set(_of_type(table, 4).values()) == {1.0}
    assert set(_of_type(table, 5).values()) == {-1.0}
    assert set(_of_type(table, 1).values()) == {2.0}
    for options in (spec.self_edges, spec.same_object, spec.same_room, spec.correct_room, spec.wrong_room):
        options.enabled = False
    assert len(_build(spec)) == 0


def test_bad_inputs_and_options() -> None:
    gen = torch.Generator().manual_seed(0)
    with pytest.raises(ValueError, match="non-negative"):
        build_edges(NODE_OBJECT, OBJECT_ROOM, 3, POS, -NEG, EdgeSpec(), gen)
    with pytest.raises(ValueError, match="pos_score"):
        build_edges(NODE_OBJECT, OBJECT_ROOM, 3, POS[:, :2], NEG, EdgeSpec(), gen)
    with pytest.raises(ValueError, match="object_room"):
        build_edges(NODE_OBJECT, torch.tensor([0, 0, 3]), 3, POS, NEG, EdgeSpec(), gen)
    with pytest.raises(ValueError, match="object_room values must lie in 0..2"):  # one negative among valid ids
        build_edges(NODE_OBJECT, torch.tensor([2, -1, 1]), 3, POS, NEG, EdgeSpec(), gen)
    with pytest.raises(ValueError, match="node_object values must lie in 0..2"):  # 3 names no object: one past the end
        build_edges(torch.tensor([0, 3]), OBJECT_ROOM, 3, POS, NEG, EdgeSpec(), gen)
    for node_object, object_room in ((NODE_OBJECT[None], OBJECT_ROOM), (NODE_OBJECT, OBJECT_ROOM[None])):
        with pytest.raises(ValueError, match="node_object and object_room must be 1-D"):
            build_edges(node_object, object_room, 3, POS, NEG, EdgeSpec(), gen)
    with pytest.raises(ValueError, match=r"share one \(E,\) shape"):
        EdgeTable(*(torch.zeros(1, 2, dtype=dtype) for dtype in (torch.long, torch.long, torch.float32, torch.long)))
    with pytest.raises(ValueError, match="mode"):
        SameRoomEdges(mode="gaussian")
    with pytest.raises(ValueError, match="low"):
        SameRoomEdges(low=0.8, high=0.7)


def test_negative_weight_policies() -> None:
    table = _build()
    n_negative = int((table.weight < 0).sum())
    assert n_negative == 18  # type-5 edges except the two of node 2 <-> room 2, whose score is 0
    clamped = resolve_negative_weights(table, "clamp")
    assert len(clamped) == len(table) and (clamped.weight >= 0).all()
    assert torch.equal(clamped.weight[table.etype != 5], table.weight[table.etype != 5])
    assert torch.equal(clamped.weight[table.etype == 5], torch.zeros(20))  # every type-5 weight is <= 0
    assert torch.equal(clamped.src, table.src) and torch.equal(clamped.dst, table.dst)
    absolute = resolve_negative_weights(table, "abs")
    assert torch.equal(absolute.weight, table.weight.abs())
    wrong = _of_type(absolute, 5)  # the magnitudes of NEG[object, room], both directions
    assert wrong[(0, 6)] == wrong[(6, 0)] == pytest.approx(0.4) and wrong[(3, 5)] == pytest.approx(0.6)
    assert wrong[(2, 7)] == 0.0 and wrong[(4, 7)] == pytest.approx(0.25)
    dropped = resolve_negative_weights(table, "drop")
    assert len(dropped) == len(table) - n_negative and dropped.counts()["wrong_room"] == 2
    assert _of_type(dropped, 5) == {(2, 7): 0.0, (7, 2): 0.0}
    with pytest.raises(ValueError, match=r"18 negative edge weights.*wrong_room.: 18"):
        resolve_negative_weights(table, "error")
    assert torch.equal(resolve_negative_weights(clamped, "error").weight, clamped.weight)
    with pytest.raises(ValueError, match="policy"):
        resolve_negative_weights(table, "ignore")


def test_validate_weights() -> None:
    table = _build()
    with pytest.raises(ValueError, match="negative.*wrong_room"):
        validate_weights(table)
    clean = resolve_negative_weights(table, "clamp")
    validate_weights(clean)
    clean.weight[0] = float("nan")
    clean.weight[-1] = float("inf")
    with pytest.raises(ValueError, match=r"'NaN': \{'self': 1\}.*'inf': \{'wrong_room': 1\}"):
        validate_weights(clean)


def test_a_graph_without_object_nodes_has_room_self_edges_only() -> None:
    empty = torch.empty(0, dtype=torch.long)
    table = build_edges(empty, OBJECT_ROOM, 3, POS, NEG, EdgeSpec(), torch.Generator().manual_seed(0))
    assert table.counts() == {"self": 3, "same_object": 0, "same_room": 0, "correct_room": 0, "wrong_room": 0}
    assert torch.equal(table.src, torch.arange(3)) and torch.equal(table.dst, torch.arange(3))


def test_self_edges_only() -> None:
    table = self_edges_only(4)
    assert torch.equal(table.src, torch.arange(4)) and torch.equal(table.dst, torch.arange(4))
    assert table.counts()["self"] == 4 and sum(table.counts().values()) == 4
    validate_weights(table)


def test_paper_scale_same_room_count() -> None:
    gen = torch.Generator().manual_seed(0)
    n_objects, per_object, n_rooms = 268, 15, 17
    object_room = torch.randint(0, n_rooms, (n_objects,), generator=gen)
    node_object = torch.arange(n_objects).repeat_interleave(per_object)
    scores = torch.rand(n_objects, n_rooms, generator=gen)
    table = build_edges(node_object, object_room, n_rooms, scores, scores, EdgeSpec(), gen)
    objects_per_room = torch.bincount(object_room, minlength=n_rooms)
    nodes_per_room = objects_per_room * per_object
    pairs = nodes_per_room * (nodes_per_room - 1) // 2 - objects_per_room * per_object * (per_object - 1) // 2
    counts = table.counts()
    assert counts["same_room"] == 2 * int(pairs.sum())
    assert counts["same_object"] == 2 * n_objects * per_object * (per_object - 1) // 2
    assert counts["wrong_room"] == 2 * n_objects * per_object * (n_rooms - 1)
