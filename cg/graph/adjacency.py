"""GCN-normalised adjacency, built once per graph and reused every forward.

PyG's ``GCNConv(normalize=True)`` re-runs :func:`torch_geometric.nn.conv.gcn_conv.gcn_norm`
and a scatter-based message pass over every edge on every call; at paper scale
(~4,050 nodes, ~1.2 M edges) that dominates an epoch. The normalised matrix only
depends on the graph, so it is computed here once, as a sparse CSR tensor that
:class:`cg.model.layers.PrecomputedGCNConv` multiplies with.

Layout: CSR with int32 indices. Measured on the 2-core CPU (1.22 M nnz, 4,052 nodes,
float32) for ``adj @ h``: CSR 8.9 / 4.3 / 2.7 ms at 256 / 128 / 64 columns, COO 45 / 37 / 34 ms;
int64 CSR indices add an index copy per call (~1 ms).
Torch's built-in backward of either layout re-transposes the matrix on every
call (60-150 ms); the layer therefore takes the CSR of the transpose
(:func:`csr_transpose`, computed once) and keeps backward as fast as forward.
"""
from __future__ import annotations

import warnings
from collections.abc import Sequence

import torch
from torch import Tensor


def gcn_normalized_adjacency(
    edge_index: Tensor,
    edge_weight: Tensor | None,
    num_nodes: int,
    add_self_loops: bool = False,
) -> Tensor:
    r"""Symmetric GCN normalisation :math:`\hat A = D^{-1/2} (A [+ I]) D^{-1/2}` as a CSR matrix.

    Same semantics as PyG's ``gcn_norm(edge_index, edge_weight, num_nodes,
    improved=False, add_self_loops=add_self_loops, flow="source_to_target")``:

    * edge ``e = (j, i) = (edge_index[0, e], edge_index[1, e])`` sends ``h[j]`` to node ``i``;
    * ``deg[i] = sum of edge_weight[e] over edges with edge_index[1, e] == i`` (in-degree
      at the target), ``deg^{-1/2}`` of a zero degree is 0;
    * ``norm[e] = deg[j]^{-1/2} * edge_weight[e] * deg[i]^{-1/2}``;
    * ``add_self_loops=True`` follows ``add_remaining_self_loops``: every existing
      self edge is replaced by one loop per node, keeping the existing loop's
      weight and filling 1 where a node had none;
    * duplicate edges add up, as they do in message passing.

    The result ``adj`` satisfies ``adj @ h == GCNConv propagation of h``, i.e.
    ``adj[i, j] = sum of norm[e] over edges (j -> i)``; for a symmetric edge list it is exactly symmetric.

    Args:
        edge_index: ``(2, E)`` integer tensor of (source, target) node ids in ``[0, num_nodes)``.
        edge_weight: ``(E,)`` finite, non-negative float weights; ``None`` means all ones.
        num_nodes: number of nodes ``N``.
        add_self_loops: add the remaining self loops with weight 1 (PyG's default);
            ``False`` when the edge list already holds explicit self edges.

    Returns:
        ``(N, N)`` ``torch.sparse_csr`` tensor, values in ``edge_weight``'s dtype (float32 if ``None``).

    Raises:
        ValueError: malformed shapes, indices out of range, non-float, non-finite or negative weights.
    """
    return gcn_normalized_parts(edge_index, edge_weight, num_nodes, add_self_loops)[0]


def gcn_normalized_parts(edge_index: Tensor, edge_weight: Tensor | None, num_nodes: int, add_self_loops: bool = False,
                         blocks: Sequence[tuple[Tensor, Tensor]] = ()) -> tuple[Tensor, list[Tensor]]:
    """:func:`gcn_normalized_adjacency` of a graph whose edges are the edge list plus dense blocks, in parts.

    ``blocks``: ``(members (m,), weight (m, m))`` pairs, ``weight`` symmetric, finite and non-negative,
    ``weight[a, b]`` the weight of the edges between ``members[a]`` and ``members[b]`` (both directions).
    Returns the ``(N, N)`` CSR of the edge list's entries and each block's entries ``(m, m)``, normalised
    by the degrees of the whole graph; their sum is the whole graph's adjacency (exactly symmetric for a
    symmetric edge list). Without blocks the CSR is :func:`gcn_normalized_adjacency`'s, bit for bit.
    """
    _validate(edge_index, edge_weight, num_nodes)
    edge_index = edge_index.long()
    if edge_weight is None:
        edge_weight = torch.ones(edge_index.size(1), device=edge_index.device)
    if add_self_loops:
        edge_index, edge_weight = _add_remaining_self_loops(edge_index, edge_weight, num_nodes)
    source, target = edge_index
    degree = torch.zeros(num_nodes, dtype=edge_weight.dtype, device=edge_weight.device)
    degree.index_add_(0, target, edge_weight)
    for members, weight in blocks:
        degree.index_add_(0, members, weight.sum(1))
    inv_sqrt = degree.pow(-0.5)
    inv_sqrt.masked_fill_(torch.isinf(inv_sqrt), 0.0)
    # the two degree factors first: their product is the same both ways, so a symmetric edge list
    # gives an exactly symmetric matrix (PyG's left-to-right product differs in the last bit)
    norm = edge_weight * (inv_sqrt[source] * inv_sqrt[target])
    # Row = receiving node, so that adj @ h aggregates into the target like message passing.
    # Indices were range-checked above; invariant checks would only repeat that.
    coo = torch.sparse_coo_tensor(
        torch.stack([target, source]), norm, (num_nodes, num_nodes), check_invariants=False
    )
    scaled = [weight * (inv_sqrt[members][:, None] * inv_sqrt[members][None, :]) for members, weight in blocks]
    return int32_csr(coo.coalesce()), scaled


def mean_adjacency(edge_index: Tensor, num_nodes: int) -> Tensor:
    """GraphSAGE's mean over in-neighbours as an ``(N, N)`` CSR: ``M[i, j]`` = the number of edges
    ``j -> i`` over the number of edges into ``i`` (PyG's ``aggr="mean"``: weights ignored, a repeated
    edge counted each time, a node with none gets 0), so that ``M @ h`` is that mean of ``h``."""
    _validate(edge_index, None, num_nodes)
    source, target = edge_index.long()
    ones = torch.ones_like(target, dtype=torch.float)
    count = torch.zeros(num_nodes, device=target.device).index_add_(0, target, ones)
    coo = torch.sparse_coo_tensor(torch.stack([target, source]), 1.0 / count[target], (num_nodes, num_nodes),
                                  check_invariants=False)  # range-checked above
    return int32_csr(coo.coalesce())


def csr_transpose(adj: Tensor) -> Tensor:
    """The ``(M, N)`` CSR transpose of an ``(N, M)`` CSR matrix; compute it once, it costs ~80 ms at paper scale."""
    if adj.layout != torch.sparse_csr:
        raise ValueError(f"expected a sparse CSR tensor, got layout {adj.layout}")
    return int32_csr(adj.to_sparse_coo().t().coalesce())


def int32_csr(matrix: Tensor) -> Tensor:
    """A coalesced COO or a CSR matrix as CSR with int32 indices where they fit: torch's MKL (LP64)
    kernels otherwise copy int64 indices to int32 on every product."""
    with warnings.catch_warnings():  # "sparse CSR support is in beta", once per process: known, not news
        warnings.filterwarnings("ignore", "Sparse CSR tensor support is in beta")
        csr = matrix if matrix.layout == torch.sparse_csr else matrix.to_sparse_csr()
    if max(csr._nnz(), *csr.shape) >= torch.iinfo(torch.int32).max:
        return csr
    return torch.sparse_csr_tensor(
        csr.crow_indices().int(), csr.col_indices().int(), csr.values(), csr.shape, check_invariants=False
    )


def _validate(edge_index: Tensor, edge_weight: Tensor | None, num_nodes: int) -> None:
    if isinstance(num_nodes, bool) or not isinstance(num_nodes, int) or num_nodes < 0:
        raise ValueError(f"num_nodes must be a non-negative int, got {num_nodes!r}")
    if edge_index.dim() != 2 or edge_index.size(0) != 2:
        raise ValueError(f"edge_index must have shape (2, E), got {tuple(edge_index.shape)}")
    if edge_index.dtype.is_floating_point or edge_index.dtype.is_complex or edge_index.dtype == torch.bool:
        raise ValueError(f"edge_index must be an integer tensor, got {edge_index.dtype}")
    if edge_index.numel() and (edge_index.min() < 0 or edge_index.max() >= num_nodes):
        raise ValueError(
            f"edge_index values must lie in [0, {num_nodes}), got range "
            f"[{int(edge_index.min())}, {int(edge_index.max())}]"
        )
    if edge_weight is not None:
        _validate_weight(edge_weight, edge_index.size(1))


def _validate_weight(edge_weight: Tensor, num_edges: int) -> None:
    if edge_weight.shape != (num_edges,):
        raise ValueError(f"edge_weight must have shape ({num_edges},), got {tuple(edge_weight.shape)}")
    if not edge_weight.dtype.is_floating_point:
        raise ValueError(f"edge_weight must be a float tensor, got {edge_weight.dtype}")
    finite = torch.isfinite(edge_weight)
    negative = finite & (edge_weight < 0)
    bad = ~finite | negative
    if bad.any():
        not_nan = edge_weight[~torch.isnan(edge_weight)]
        lowest = not_nan.min().item() if not_nan.numel() else float("nan")
        raise ValueError(
            f"GCN normalisation needs finite, non-negative edge weights: {int(bad.sum())} of "
            f"{num_edges} edges are bad ({int(negative.sum())} negative, {int((~finite).sum())} "
            f"NaN or inf); min weight {lowest}"
        )


def _add_remaining_self_loops(
    edge_index: Tensor, edge_weight: Tensor, num_nodes: int
) -> tuple[Tensor, Tensor]:
    """PyG's ``add_remaining_self_loops`` with fill value 1: loops appended last, existing loop weights kept."""
    is_loop = edge_index[0] == edge_index[1]
    loop_weight = edge_weight.new_ones(num_nodes)
    # Same indexed assignment as PyG, so duplicate self edges resolve the same way.
    loop_weight[edge_index[0][is_loop]] = edge_weight[is_loop]
    loops = torch.arange(num_nodes, device=edge_index.device).repeat(2, 1)
    return (
        torch.cat([edge_index[:, ~is_loop], loops], dim=1),
        torch.cat([edge_weight[~is_loop], loop_weight]),
    )
