"""Same-room cliques built as dense blocks: the same edges, weights and adjacency as the edge list."""
from __future__ import annotations

import pytest
import torch

from cg.graph.adjacency import gcn_normalized_adjacency, gcn_normalized_parts
from cg.graph.blocks import BlockAdjacency
from cg.graph.build import build_graph, clique_order
from cg.graph.edges import build_edges, build_edges_and_cliques
from cg.graph.spec import EdgeSpec, SameRoomEdges
from tests.conftest import compose_config


def _rooms(sizes=(70, 9, 100), per_object=5, seed=0):
    """Rooms of ``sizes`` object nodes (one big enough for a clique at min_clique=64, one not), numbered by room."""
    generator = torch.Generator().manual_seed(seed)
    object_room = torch.arange(len(sizes)).repeat_interleave(torch.tensor([-(-s // per_object) for s in sizes]))
    node_object = torch.arange(len(object_room)).repeat_interleave(per_object)
    node_object = node_object[clique_order(object_room[node_object])]
    pos, neg = torch.rand(2, len(object_room), len(sizes), generator=generator)
    return node_object, object_room, pos, neg


def _weights(table, etype=3):
    keep = table.etype == etype
    return {(int(s), int(d)): float(w) for s, d, w in zip(table.src[keep], table.dst[keep], table.weight[keep])}


@pytest.mark.parametrize("mode", ["uniform_random", "constant"])
def test_cliques_hold_the_same_room_edges_of_the_edge_list(mode: str) -> None:
    node_object, object_room, pos, neg = _rooms()
    spec = EdgeSpec(same_room=SameRoomEdges(mode=mode))
    listed = build_edges(node_object, object_room, 3, pos, neg, spec, torch.Generator().manual_seed(1))
    table, cliques = build_edges_and_cliques(node_object, object_room, 3, pos, neg, spec,
                                             torch.Generator().manual_seed(1), min_clique=64)
    assert [len(c.members) for c in cliques] == [70, 100]  # the 9-node room stays a pair list
    expected, found = _weights(listed), _weights(table)
    for clique in cliques:
        weight, members = clique.weight, clique.members.tolist()
        assert torch.equal(weight, weight.T) and (weight.diagonal() == 0).all()
        nonzero = (weight != 0).sum().item()
        assert nonzero == 2 * clique.pairs == sum(1 for s, d in expected if s in members and d in members)
        for (s, d), w in expected.items():  # the same draw for every pair, bit for bit
            if s in members and d in members:
                assert weight[members.index(s), members.index(d)].item() == w
    assert found == {k: v for k, v in expected.items() if not any(k[0] in c.members.tolist() for c in cliques)}
    # every other edge type is the list's, in the list's order
    assert torch.equal(table.subset(table.etype != 3).weight, listed.subset(listed.etype != 3).weight)


def test_a_room_of_min_clique_nodes_is_a_clique_and_all_cliques_leave_no_pairs() -> None:
    node_object, object_room, pos, neg = _rooms(sizes=(70, 100))
    spec = EdgeSpec()
    table, cliques = build_edges_and_cliques(node_object, object_room, 2, pos, neg, spec,
                                             torch.Generator().manual_seed(1), min_clique=70)
    assert [len(c.members) for c in cliques] == [70, 100]
    assert not (table.etype == 3).any()  # every same-room edge is in a clique, none listed
    listed = build_edges(node_object, object_room, 2, pos, neg, spec, torch.Generator().manual_seed(1))
    assert len(table) == len(listed) - int((listed.etype == 3).sum())


@pytest.mark.parametrize("overrides", [[], ["edges=binary"], ["edges.add_self_loops=true"], ["edges=no_same_room"],
                                       ["edges.spec.same_object.enabled=false"]])
def test_graph_without_the_edge_list_has_the_same_adjacency(overrides, tmp_path) -> None:
    cfg = compose_config(overrides, tmp_path)
    node_object, object_room, pos, neg = _rooms()
    x = torch.randn(len(node_object), 8, generator=torch.Generator().manual_seed(2))
    rooms = torch.randn(3, 8, generator=torch.Generator().manual_seed(3))
    graphs = [build_graph(x, node_object, object_room, rooms, pos.numpy(), neg.numpy(), cfg.edges,
                          torch.Generator().manual_seed(4), edge_list) for edge_list in (True, False)]
    listed, blocked = (g.data for g in graphs)
    assert graphs[0].counts == graphs[1].counts and torch.equal(graphs[0].pos_weight, graphs[1].pos_weight)
    dense = blocked.adj.to_dense()
    assert torch.allclose(dense, listed.adj.to_dense(), rtol=1e-6, atol=1e-9) and torch.equal(dense, dense.T)
    assert torch.allclose(blocked.adj_x, listed.adj_x, rtol=1e-5, atol=1e-6)
    same_room = "edges=no_same_room" not in overrides
    assert (blocked.edge_index is None) == same_room  # no pair list where cliques hold the edges
    assert len(blocked.adj.blocks) == len(listed.adj.blocks) == (2 if same_room else 0)


def test_negative_or_infinite_same_room_weights_are_listed_for_the_negative_weight_policy() -> None:
    node_object, object_room, pos, neg = _rooms()
    for value in (-1.0, float("inf")):
        spec = EdgeSpec(same_room=SameRoomEdges(mode="constant", value=value))
        table, cliques = build_edges_and_cliques(node_object, object_room, 3, pos, neg, spec,
                                                 torch.Generator().manual_seed(0), min_clique=64)
        assert cliques == [] and table.counts()["same_room"] > 0


def test_normalized_parts_sum_to_the_whole_graphs_adjacency() -> None:
    generator = torch.Generator().manual_seed(0)
    members = torch.tensor([1, 2, 4, 5])
    upper = torch.rand(4, 4, generator=generator).triu(1)
    block = upper + upper.T
    rows, cols = torch.nonzero(block, as_tuple=True)
    sparse = torch.tensor([[0, 3, 1, 6, 2], [3, 0, 6, 1, 2]])
    weight = torch.tensor([0.5, 0.5, 0.9, 0.9, 1.0])
    whole = gcn_normalized_adjacency(torch.cat([sparse, torch.stack([members[rows], members[cols]])], 1),
                                     torch.cat([weight, block[rows, cols]]), 7).to_dense()
    csr, (scaled,) = gcn_normalized_parts(sparse, weight, 7, blocks=[(members, block)])
    parts = csr.to_dense()
    parts[members[:, None], members[None, :]] += scaled
    assert torch.allclose(parts, whole, atol=1e-7) and torch.equal(scaled, scaled.T)
    assert torch.equal(gcn_normalized_parts(sparse, weight, 7)[0].to_dense(), gcn_normalized_adjacency(sparse, weight, 7).to_dense())


def test_a_clique_must_span_its_group() -> None:
    adj = gcn_normalized_adjacency(torch.tensor([[0, 1, 2], [0, 1, 2]]), None, 3)
    with pytest.raises(ValueError, match="clique of group 0 has shape \\(3, 3\\), but the group has 2 nodes"):
        BlockAdjacency.from_csr(adj, torch.tensor([0, 0, -1]), cliques={0: torch.zeros(3, 3)})
    blocks = BlockAdjacency.from_csr(adj, torch.tensor([0, 0, -1]), cliques={0: torch.ones(2, 2) - torch.eye(2)})
    assert len(blocks.blocks) == 1 and torch.equal(blocks.to_dense()[:2, :2], torch.ones(2, 2))  # kept dense: tiny
