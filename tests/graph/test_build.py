"""build_graph: node layout, the loss's pos_weight, counts and the propagated features, against hand-made values."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from cg.graph.build import annotation_scores, build_graph, clique_order, isolated
from cg.graph.soft_scores import soft_scores
from tests.conftest import compose_config

# as tests/graph/test_edges.py: 3 objects (GT rooms 0, 0, 1) over 5 object nodes; room nodes 5, 6, 7
NODE_OBJECT = torch.tensor([0, 0, 1, 2, 2])
OBJECT_ROOM = torch.tensor([0, 0, 1])
POS = np.array([[0.9, 0.1, 0.0], [0.8, 0.2, 0.1], [0.0, 0.7, 0.3]])
NEG = np.array([[0.0, 0.4, 0.5], [0.1, 0.3, 0.0], [0.6, 0.0, 0.25]])
X_OBJECTS = torch.arange(15, dtype=torch.float32).view(5, 3) / 10
X_ROOMS = torch.tensor([[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 3.0]])


def graph(tmp_path, *overrides):
    cfg = compose_config(list(overrides), tmp_path)
    return build_graph(X_OBJECTS, NODE_OBJECT, OBJECT_ROOM, X_ROOMS, POS, NEG, cfg.edges, torch.Generator().manual_seed(0))


def test_layout_counts_and_pos_weight_of_the_paper_edges(tmp_path):
    g = graph(tmp_path)
    assert torch.equal(g.data.x, torch.cat([X_OBJECTS, X_ROOMS]))
    assert torch.equal(g.room_nodes, torch.tensor([5, 6, 7])) and torch.equal(g.node_room, torch.tensor([0, 0, 0, 1, 1]))
    assert torch.equal(g.node_object, NODE_OBJECT)
    # the weight of each node's type-4 edge: POS[object, its true room]
    assert torch.equal(g.pos_weight, torch.tensor([0.9, 0.9, 0.8, 0.7, 0.7], dtype=torch.float32))
    assert g.counts == {"edges_self": 8, "edges_same_object": 4, "edges_same_room": 4, "edges_correct_room": 10,
                        "edges_wrong_room": 20, "nodes_objects": 5, "nodes_rooms": 3, "edges_total": 46}


@pytest.mark.parametrize("overrides, expected", [
    (["edges=abs_wrong_room"], [0.9, 0.9, 0.8, 0.7, 0.7]),  # type-5 magnitudes never leak into pos_weight
    (["edges=binary"], [1.0] * 5),
    (["edges.spec.correct_room.enabled=false"], [0.0] * 5),
])
def test_pos_weight_comes_from_the_correct_room_edge_only(tmp_path, overrides, expected):
    assert torch.equal(graph(tmp_path, *overrides).pos_weight, torch.tensor(expected))


def test_propagated_features_are_the_normalised_adjacency_times_x(tmp_path):
    g = graph(tmp_path, "edges.negative_weights=abs")
    n = 8
    weight = {}  # (target, source) -> weight, built from the edge list by plain loops
    for s, d, w in zip(g.data.edge_index[0].tolist(), g.data.edge_index[1].tolist(), g.data.edge_weight.tolist()):
        weight[(d, s)] = weight.get((d, s), 0.0) + w
    degree = [sum(w for (d, _), w in weight.items() if d == i) for i in range(n)]
    dense = torch.zeros(n, n, dtype=torch.float64)
    for (d, s), w in weight.items():
        dense[d, s] = w / math.sqrt(degree[d] * degree[s])
    expected = dense @ g.data.x.double()
    torch.testing.assert_close(g.data.adj_x.double(), expected, rtol=1e-6, atol=1e-7)
    assert torch.equal(g.data.adj_x_t, g.data.adj_x.t()) and g.data.adj_x_t.is_contiguous()
    assert (g.data.edge_weight[g.data.edge_type == 5] > 0).sum() == 18  # abs kept the magnitudes


def test_clipgraphs_default_clamps_wrong_room_edges_to_zero(tmp_path):
    g = graph(tmp_path)
    assert torch.equal(g.data.edge_weight[g.data.edge_type == 5], torch.zeros(20))


def test_a_query_graph_sees_only_itself():
    x = torch.randn(4, 3, generator=torch.Generator().manual_seed(0))
    alone = isolated(x)
    assert torch.equal(alone.edge_index, torch.arange(4).repeat(2, 1))
    torch.testing.assert_close(alone.adj_x, x, rtol=0, atol=0)


def test_clique_order_is_a_stable_sort_by_room():
    assert clique_order(torch.tensor([2, 0, 1, 0, 2, 1])).tolist() == [1, 3, 2, 5, 0, 4]


def test_annotation_scores_follow_the_objects_order(real_data):
    from cg import data

    notes, rooms = data.housekeep_annotations(), data.rooms()
    recep_room = np.array([rooms.index(room) for room, _ in notes.receptacles])
    pos, neg = soft_scores(notes.ranks, recep_room, len(rooms))
    names = [notes.objects[7], notes.objects[3]]
    got_pos, got_neg = annotation_scores(names, None)
    np.testing.assert_array_equal(got_pos, pos[[7, 3]])
    np.testing.assert_allclose(got_neg, neg[[7, 3]], rtol=1e-12, atol=0)  # summed over these objects alone
    filtered, _ = annotation_scores(names, 0.8)
    assert (filtered <= got_pos).all() and (filtered != got_pos).any()


def test_same_room_cliques_become_dense_blocks_in_node_order(tmp_path):
    """Two rooms of 70 single-node objects, built in clique order: one dense block per room, the room nodes in
    none, and no gather in a product (the layout the README's speed section promises)."""
    object_room = torch.arange(2).repeat_interleave(70)
    n = len(object_room)
    x = torch.randn(n, 4, generator=torch.Generator().manual_seed(0))
    cfg = compose_config([], tmp_path)
    g = build_graph(x, torch.arange(n), object_room, torch.eye(4)[:2], np.full((n, 2), 0.5), np.full((n, 2), 0.2),
                    cfg.edges, torch.Generator().manual_seed(0))
    adj = g.data.adj
    assert adj.order is None and adj.starts == (0, 70) and [b.shape for b in adj.blocks] == [(70, 70), (70, 70)]
    dense = adj.to_dense()
    torch.testing.assert_close(adj.blocks[1], dense[70:140, 70:140], rtol=0, atol=0)
    assert (dense[140:, 140:] != 0).sum() == 2  # the rooms see themselves (and their objects, in the rest)
