"""BlockAdjacency: the same matrix as the CSR it splits, products and gradients included."""
from __future__ import annotations

import pytest
import torch

from cg.graph.adjacency import gcn_normalized_adjacency
from cg.graph.blocks import BlockAdjacency


def _clique_graph(seed: int = 0):
    """Three cliques (random symmetric weights) over shuffled node ids, plus sparse cross edges and one
    ungrouped node; some cross edges weigh exactly 0."""
    generator = torch.Generator().manual_seed(seed)
    groups = torch.tensor([2, 0, 1, 0, 2, -1, 1, 0, 2, 1, 0])
    n = len(groups)
    src, dst = torch.triu_indices(n, n, offset=1)
    clique = (groups[src] == groups[dst]) & (groups[src] >= 0)
    cross = ~clique & (torch.rand(len(src), generator=generator) < 0.3)
    pick = clique | cross
    weight = 0.5 + 0.2 * torch.rand(int(pick.sum()), generator=generator)
    weight[cross[pick] & (torch.rand(int(pick.sum()), generator=generator) < 0.5)] = 0.0
    src, dst = src[pick], dst[pick]
    loops = torch.arange(n)
    edge_index = torch.stack([torch.cat([src, dst, loops]), torch.cat([dst, src, loops])])
    return gcn_normalized_adjacency(edge_index, torch.cat([weight, weight, torch.ones(n)]), n), groups


def _cliques_first(adj, groups):
    """The same graph as a dense matrix, renumbered so each clique is contiguous and ungrouped nodes come last."""
    order = torch.argsort(torch.where(groups < 0, 99, groups), stable=True)
    return adj.to_dense()[order][:, order], groups[order]


def test_blocks_and_rest_rebuild_the_matrix() -> None:
    adj, groups = _clique_graph()
    blocks = BlockAdjacency.from_csr(adj, groups, min_size=1)
    assert len(blocks.blocks) == 3 and sorted(len(b) for b in blocks.blocks) == [3, 3, 4]
    assert torch.allclose(blocks.to_dense(), adj.to_dense(), atol=1e-7)
    # the rest holds only cross-group entries, none of them zero
    rest = blocks.rest.to_sparse_coo().coalesce()
    (row, col), value = rest.indices(), rest.values()
    assert not ((groups[row] == groups[col]) & (groups[row] >= 0)).any() and (value != 0).all()


def test_product_and_gradient_match_the_csr() -> None:
    adj, groups = _clique_graph(seed=1)
    blocks = BlockAdjacency.from_csr(adj, groups, min_size=1)
    h = torch.randn(adj.shape[0], 5, dtype=torch.float32, requires_grad=True)
    upstream = torch.randn(adj.shape[0], 5)
    (blocks @ h).backward(upstream)
    assert torch.allclose(blocks @ h.detach(), adj @ h.detach(), atol=1e-6)
    assert torch.allclose(h.grad, adj.to_dense().T @ upstream, atol=1e-6)


def test_gradcheck_double() -> None:
    adj, groups = _clique_graph(seed=2)
    adj = adj.to_sparse_coo().double().to_sparse_csr()
    blocks = BlockAdjacency.from_csr(adj, groups, min_size=1)
    h = torch.randn(adj.shape[0], 3, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda t: blocks @ t, (h,))


@pytest.mark.parametrize("options", [{"min_density": 1.01, "min_size": 1}, {"min_size": 5}])
def test_sparse_or_small_groups_stay_in_the_rest(options) -> None:
    adj, groups = _clique_graph()
    blocks = BlockAdjacency.from_csr(adj, groups, **options)  # no block dense enough / large enough
    assert blocks.blocks == () and torch.allclose(blocks.to_dense(), adj.to_dense(), atol=1e-7)
    h = torch.randn(adj.shape[0], 4, requires_grad=True)
    (blocks @ h).sum().backward()
    assert torch.allclose(h.grad, adj.to_dense().T @ torch.ones(adj.shape[0], 4), atol=1e-6)


def test_rejects_groups_of_the_wrong_length() -> None:
    adj, groups = _clique_graph()
    with pytest.raises(ValueError, match=r"groups must have shape \(11,\)"):
        BlockAdjacency.from_csr(adj, groups[:-1])


def test_nodes_already_in_clique_order_need_no_gather() -> None:
    adj, groups = _clique_graph(seed=3)
    order = torch.argsort(groups, stable=True)  # renumber the nodes so each clique is contiguous
    dense = adj.to_dense()[order][:, order]
    blocks = BlockAdjacency.from_csr(dense.to_sparse_csr(), groups[order], min_size=1)
    assert blocks.order is None and blocks.inverse is None and len(blocks.blocks) == 3
    h = torch.randn(len(groups), 4)
    assert torch.allclose(blocks @ h, dense @ h, atol=1e-6)


def test_contiguous_groups_with_ungrouped_nodes_after_them_need_no_gather() -> None:
    adj, groups = _clique_graph(seed=4)
    dense, groups = _cliques_first(adj, groups)
    blocks = BlockAdjacency.from_csr(dense.to_sparse_csr(), groups, min_size=1)
    assert blocks.order is None and blocks.starts == (0, 4, 7)  # group 0 has 4 nodes, 1 and 2 have 3
    h = torch.randn(len(groups), 4, requires_grad=True)
    upstream = torch.randn(len(groups), 4)
    (blocks @ h).backward(upstream)
    assert torch.allclose(blocks @ h.detach(), dense @ h.detach(), atol=1e-6)
    assert torch.allclose(h.grad, dense.T @ upstream, atol=1e-6)


def test_one_contiguous_group_among_interleaved_ones_still_gathers() -> None:
    adj, groups = _clique_graph(seed=5)
    dense, ordered = _cliques_first(adj, groups)
    swap = torch.arange(len(groups))
    swap[[4, 7]] = swap[[7, 4]]  # interleave groups 1 and 2; group 0 (nodes 0-3) stays contiguous
    dense, ordered = dense[swap][:, swap], ordered[swap]
    blocks = BlockAdjacency.from_csr(dense.to_sparse_csr(), ordered, min_size=1)
    assert blocks.order is not None
    h = torch.randn(len(groups), 4)
    assert torch.allclose(blocks @ h, dense @ h, atol=1e-6)


@pytest.mark.parametrize("clique_first", [False, True])  # shuffled ids (gathers) / contiguous cliques (none)
def test_rows_product_and_gradient_are_those_rows_of_the_full_product(clique_first: bool) -> None:
    adj, groups = _clique_graph(seed=5)
    if clique_first:
        dense, groups = _cliques_first(adj, groups)
        adj = dense.to_sparse_csr()
    blocks = BlockAdjacency.from_csr(adj, groups, min_size=1)
    assert (blocks.order is None) == clique_first
    rows = torch.tensor([7, 2, 5, 2, 10, 0])  # unsorted, a repeat, the ungrouped node
    h = torch.randn(adj.shape[0], 4, requires_grad=True)
    upstream = torch.randn(len(rows), 4)
    blocks.matmul_rows(h, rows).backward(upstream)
    dense = adj.to_dense()
    assert torch.allclose(blocks.matmul_rows(h.detach(), rows), (dense @ h.detach())[rows], atol=1e-6)
    assert torch.allclose(h.grad, dense[rows].T @ upstream, atol=1e-6)
    h64 = torch.randn(adj.shape[0], 3, dtype=torch.float64, requires_grad=True)
    blocks64 = BlockAdjacency.from_csr(adj.to_sparse_coo().double().to_sparse_csr(), groups, min_size=1)
    assert torch.autograd.gradcheck(lambda t: blocks64.matmul_rows(t, rows), (h64,))


def test_symmetric_blocks_share_their_transpose_and_asymmetric_ones_keep_it() -> None:
    adj, groups = _clique_graph(seed=6)
    dense = adj.to_dense()
    assert torch.equal(dense, dense.T)  # a symmetric edge list normalises to an exactly symmetric matrix
    symmetric = BlockAdjacency.from_csr(adj, groups, min_size=1)
    assert all(b is t for b, t in zip(symmetric.blocks, symmetric.blocks_t))
    skewed = dense * (1 + torch.rand(dense.shape, generator=torch.Generator().manual_seed(0)))
    blocks = BlockAdjacency.from_csr(skewed.to_sparse_csr(), groups, min_size=1)
    assert not any(b is t for b, t in zip(blocks.blocks, blocks.blocks_t))
    h = torch.randn(len(groups), 4, requires_grad=True)
    upstream = torch.randn(len(groups), 4)
    (blocks @ h).backward(upstream)
    assert torch.allclose(h.grad, skewed.T @ upstream, atol=1e-6)
