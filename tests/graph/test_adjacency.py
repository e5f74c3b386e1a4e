"""gcn_normalized_adjacency: hand-computed values, PyG gcn_norm equivalence, validation."""
from __future__ import annotations

import math

import pytest
import torch
from torch_geometric.nn.conv.gcn_conv import gcn_norm

from cg.graph.adjacency import csr_transpose, gcn_normalized_adjacency

# 4 nodes: 0<->1 (0.5), 1<->2 (2.0), 2->3 (1.0) one way, 3->0 (0.25) one way, self loop at 1 (3.0).
EDGES = [(0, 1, 0.5), (1, 0, 0.5), (1, 2, 2.0), (2, 1, 2.0), (2, 3, 1.0), (3, 0, 0.25), (1, 1, 3.0)]


def _hand_graph() -> tuple[torch.Tensor, torch.Tensor]:
    edge_index = torch.tensor([[s for s, _, _ in EDGES], [t for _, t, _ in EDGES]])
    return edge_index, torch.tensor([w for _, _, w in EDGES], dtype=torch.float64)


def _expected(edges: list[tuple[int, int, float]], n: int) -> list[list[float]]:
    """D^-1/2 A D^-1/2 by plain loops: deg = weighted in-degree, entry [target][source]."""
    degree = [0.0] * n
    for _, target, weight in edges:
        degree[target] += weight
    inv_sqrt = [1 / math.sqrt(d) if d > 0 else 0.0 for d in degree]
    matrix = [[0.0] * n for _ in range(n)]
    for source, target, weight in edges:
        matrix[target][source] += inv_sqrt[source] * weight * inv_sqrt[target]
    return matrix


def _pyg_dense(edge_index, edge_weight, n, add_self_loops) -> torch.Tensor:
    index, value = gcn_norm(edge_index, edge_weight, n, add_self_loops=add_self_loops, dtype=torch.float64)
    return torch.zeros(n, n, dtype=value.dtype).index_put_((index[1], index[0]), value, accumulate=True)


def _random_graph(n: int, e: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    generator = torch.Generator().manual_seed(seed)
    # Duplicates, self loops (some repeated) and one-way edges all occur at this density.
    edge_index = torch.randint(0, n, (2, e), generator=generator)
    return edge_index, torch.rand(e, generator=generator, dtype=torch.float64) * 2


def test_hand_graph_without_self_loops() -> None:
    edge_index, edge_weight = _hand_graph()
    adj = gcn_normalized_adjacency(edge_index, edge_weight, 4)
    expected = torch.tensor(_expected(EDGES, 4), dtype=torch.float64)
    torch.testing.assert_close(adj.to_dense(), expected, rtol=0, atol=1e-12)
    # Entry [0, 3] is edge 3->0: in-degrees are 0.5 + 0.25 at node 0 and 1.0 (2->3) at node 3.
    assert adj.to_dense()[0, 3].item() == pytest.approx(0.25 / math.sqrt(0.75 * 1.0))


def test_hand_graph_with_remaining_self_loops() -> None:
    edge_index, edge_weight = _hand_graph()
    adj = gcn_normalized_adjacency(edge_index, edge_weight, 4, add_self_loops=True)
    # Existing loop at 1 keeps weight 3.0, the others get 1.0.
    with_loops = [edge for edge in EDGES if edge[0] != edge[1]] + [(0, 0, 1.0), (1, 1, 3.0), (2, 2, 1.0), (3, 3, 1.0)]
    expected = torch.tensor(_expected(with_loops, 4), dtype=torch.float64)
    torch.testing.assert_close(adj.to_dense(), expected, rtol=0, atol=1e-12)


def test_zero_in_degree_node_gives_zero_row_and_column() -> None:
    adj = gcn_normalized_adjacency(torch.tensor([[0], [1]]), torch.tensor([1.0]), 3).to_dense()
    # Node 0 only sends: deg 0 -> deg^-1/2 := 0, so even its out-edge 0->1 vanishes (PyG's rule).
    assert torch.equal(adj, torch.zeros(3, 3))


@pytest.mark.parametrize("add_self_loops", [False, True])
@pytest.mark.parametrize("seed", [0, 1])
def test_matches_pyg_gcn_norm(add_self_loops: bool, seed: int) -> None:
    edge_index, edge_weight = _random_graph(12, 60, seed)
    adj = gcn_normalized_adjacency(edge_index, edge_weight, 12, add_self_loops=add_self_loops)
    expected = _pyg_dense(edge_index, edge_weight, 12, add_self_loops)
    torch.testing.assert_close(adj.to_dense(), expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("add_self_loops", [False, True])
def test_none_weight_means_ones(add_self_loops: bool) -> None:
    edge_index, _ = _random_graph(8, 30, 2)
    ones = torch.ones(30)
    torch.testing.assert_close(
        gcn_normalized_adjacency(edge_index, None, 8, add_self_loops).to_dense(),
        gcn_normalized_adjacency(edge_index, ones, 8, add_self_loops).to_dense(),
    )


def test_layout_dtype_and_shape() -> None:
    edge_index, edge_weight = _random_graph(10, 40, 3)
    adj = gcn_normalized_adjacency(edge_index, edge_weight, 10)
    assert adj.layout == torch.sparse_csr and adj.shape == (10, 10) and adj.dtype == torch.float64
    assert adj.crow_indices().dtype == torch.int32 and adj.col_indices().dtype == torch.int32


def test_empty_graph() -> None:
    empty = torch.empty(2, 0, dtype=torch.long)
    assert torch.equal(gcn_normalized_adjacency(empty, torch.empty(0), 3).to_dense(), torch.zeros(3, 3))
    assert torch.equal(gcn_normalized_adjacency(empty, torch.empty(0), 3, add_self_loops=True).to_dense(), torch.eye(3))
    assert gcn_normalized_adjacency(empty, None, 0).shape == (0, 0)  # no nodes at all is valid too


def test_symmetric_edges_give_symmetric_matrix() -> None:
    edge_index, edge_weight = _random_graph(10, 40, 4)
    both = torch.cat([edge_index, edge_index.flip(0)], dim=1)
    dense = gcn_normalized_adjacency(both, torch.cat([edge_weight, edge_weight]), 10).to_dense()
    torch.testing.assert_close(dense, dense.T, rtol=0, atol=1e-15)


def test_csr_transpose() -> None:
    edge_index, edge_weight = _random_graph(9, 30, 5)
    adj = gcn_normalized_adjacency(edge_index, edge_weight, 9)
    adj_t = csr_transpose(adj)
    assert adj_t.layout == torch.sparse_csr
    torch.testing.assert_close(adj_t.to_dense(), adj.to_dense().T, rtol=0, atol=0)
    with pytest.raises(ValueError, match="CSR"):
        csr_transpose(adj.to_dense())


@pytest.mark.parametrize(
    ("bad_value", "message"),
    [
        (-0.3, r"1 of 3 edges are bad \(1 negative, 0 NaN or inf\); min weight -0\.3"),
        (float("nan"), r"1 of 3 edges are bad \(0 negative, 1 NaN or inf\); min weight 0\.5"),
        (float("inf"), r"1 of 3 edges are bad \(0 negative, 1 NaN or inf\)"),
        (float("-inf"), r"1 of 3 edges are bad \(0 negative, 1 NaN or inf\); min weight -inf"),
    ],
)
def test_rejects_bad_weights(bad_value: float, message: str) -> None:
    edge_index = torch.tensor([[0, 1, 1], [1, 0, 1]])
    with pytest.raises(ValueError, match=message):
        gcn_normalized_adjacency(edge_index, torch.tensor([0.5, bad_value, 1.0]), 2)


def test_rejects_many_negative_weights_with_count_and_min() -> None:
    edge_index, _ = _random_graph(5, 10, 6)
    weight = torch.tensor([1.0, -1.0, -2.5, 0.0, 3.0, -0.1, 1.0, 1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match=r"3 of 10 edges are bad \(3 negative.*min weight -2\.5"):
        gcn_normalized_adjacency(edge_index, weight, 5)


@pytest.mark.parametrize(
    ("edge_index", "edge_weight", "num_nodes", "message"),
    [
        (torch.tensor([[0, 1]]), torch.ones(2), 2, r"shape \(2, E\)"),
        (torch.tensor([[0, 1], [1, 0]]), torch.ones(3), 2, r"edge_weight must have shape \(2,\)"),
        (torch.tensor([[0, 2], [1, 0]]), torch.ones(2), 2, r"must lie in \[0, 2\).*\[0, 2\]"),
        (torch.tensor([[0, -1], [1, 0]]), torch.ones(2), 2, r"must lie in \[0, 2\)"),
        (torch.tensor([[0.0, 1.0], [1.0, 0.0]]), torch.ones(2), 2, "integer tensor"),
        (torch.tensor([[0, 1], [1, 0]]), torch.ones(2, dtype=torch.long), 2, "float tensor"),
        (torch.tensor([[0, 1], [1, 0]]), torch.ones(2), -1, "non-negative int"),
        (torch.tensor([[0, 1], [1, 0]]), torch.ones(2), 2.0, "non-negative int"),
        (torch.tensor([[0, 1], [1, 0]]), torch.ones(2), True, "non-negative int"),
        (torch.tensor([[0, 1], [1, 0]]) > 0, torch.ones(2), 2, "integer tensor"),
        (torch.zeros(2, 2, 1, dtype=torch.long), torch.ones(2), 2, r"shape \(2, E\)"),
    ],
)
def test_rejects_malformed_input(edge_index, edge_weight, num_nodes, message) -> None:
    with pytest.raises(ValueError, match=message):
        gcn_normalized_adjacency(edge_index, edge_weight, num_nodes)
