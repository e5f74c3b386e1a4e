"""PyG's ``GATConv`` and ``SAGEConv`` computed over whole neighbourhoods instead of edge by edge.

PyG's layers gather a ``(E, C)`` message per edge and scatter them back: on the knowledge graph
(127 text nodes with 5,297 edges in the ablation grid, a third of all pairs; 4,052 image nodes with
1.2 M edges at paper scale) that is memory traffic many times the size of the node features, and it
was most of a GAT or SAGE training step (31 and 17 ms of the text graph's, one thread). Here the same
functions run as products: GAT's attention as a dense ``(H, N, N)`` matrix times the node features
(2.3 ms for the first layer's forward and backward where PyG took 17), SAGE's mean as a CSR product
(:func:`cg.graph.adjacency.mean_adjacency`). Parameters, their names, shapes and initialisation are
the PyG layers' own (these subclass them), so state dicts load either way; outputs agree with PyG's
to float32 rounding (the sums run in another order), which the tests check, with gradients.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor
from torch_geometric.nn import GATConv, SAGEConv

from cg.graph.adjacency import csr_transpose, mean_adjacency
from cg.model.layers import propagate


def dense_edges(edge_index: Tensor, edge_weight: Tensor, num_nodes: int) -> tuple[Tensor, Tensor]:
    """``(mask, weight)``, both ``(N, N)``: ``mask[i, j]`` whether the edge ``j -> i`` exists and
    ``weight[i, j]`` its weight (0 elsewhere). ``edge_index (2, E)`` (source, target), ``edge_weight (E,)``.

    Raises ``ValueError`` for a repeated edge: PyG's attention gives each copy its own share of the
    softmax, which one matrix entry cannot hold."""
    src, dst = edge_index
    mask = torch.zeros(num_nodes, num_nodes, dtype=torch.bool, device=edge_index.device)
    mask[dst, src] = True
    if int(mask.sum()) != edge_index.shape[1]:
        raise ValueError(f"edge_index lists {edge_index.shape[1] - int(mask.sum())} edge(s) more than once; "
                         "dense attention needs each (source, target) pair at most once")
    weight = torch.zeros(num_nodes, num_nodes, dtype=edge_weight.dtype, device=edge_weight.device)
    weight[dst, src] = edge_weight
    return mask, weight


def mean_operators(edge_index: Tensor, x: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """SAGE's mean over in-neighbours on the graph of ``edge_index (2, E)`` and features ``x (N, d)``: the
    ``(N, N)`` CSR operator (:func:`~cg.graph.adjacency.mean_adjacency`), its transpose (the backward's)
    and the mean of ``x`` itself ``(N, d)`` (the first layer's, constant with the features)."""
    mean = mean_adjacency(edge_index, x.shape[0])
    return mean, csr_transpose(mean), mean @ x


class DenseGATConv(GATConv):
    """``GATConv(in, out, heads, concat=False, edge_dim=1, add_self_loops=False)`` (attention dropout 0),
    the attention of all pairs at once: ``x (N, in)`` and :func:`dense_edges` -> ``(N, out)``.

    Per head ``h``: ``e[i, j] = LeakyReLU(a_dst . x'_i + a_src . x'_j + w_ij (W_e . a_e))`` over the edges
    ``j -> i`` (``x' = lin(x)``; GATConv's edge term ``a_e . (W_e w_ij)`` factors so since its edge
    feature is the scalar weight), softmax over each ``i``'s sources (a node without any gets 0, as in
    PyG, plus the bias), ``out_i = mean_h sum_j alpha[i, j] x'_j + bias``.
    """

    def __init__(self, in_channels: int, out_channels: int, heads: int = 1, negative_slope: float = 0.2):
        super().__init__(in_channels, out_channels, heads=heads, concat=False, negative_slope=negative_slope,
                         edge_dim=1, add_self_loops=False)

    def forward(self, x: Tensor, edges: tuple[Tensor, Tensor]) -> Tensor:  # type: ignore[override]
        mask, weight = edges
        heads, width = self.heads, self.out_channels
        h = self.lin(x).view(-1, heads, width)
        to_source = (h * self.att_src).sum(-1).T  # (H, N)
        to_target = (h * self.att_dst).sum(-1).T
        per_weight = (self.lin_edge.weight.view(heads, width) * self.att_edge.view(heads, width)).sum(-1)
        score = to_target[:, :, None] + to_source[:, None, :] + weight * per_weight[:, None, None]  # (H, N, N)
        score = F.leaky_relu(score, self.negative_slope).masked_fill(~mask, float("-inf"))
        # PyG's softmax: the max (not differentiated) subtracted, 1e-16 added to the sum
        top = score.detach().amax(-1, keepdim=True).nan_to_num(neginf=0.0)
        weights = (score - top).exp()
        alpha = weights / (weights.sum(-1, keepdim=True) + 1e-16)
        out = torch.bmm(alpha, h.transpose(0, 1)).mean(0)
        return out if self.bias is None else out + self.bias


class MeanSAGEConv(SAGEConv):
    """``SAGEConv(in, out)`` (mean aggregation, root weight): ``lin_l(mean_{j -> i} x_j) + lin_r(x_i)``,
    the mean a product with :func:`cg.graph.adjacency.mean_adjacency`'s ``(N, N)`` CSR ``mean_adj``
    (``mean_adj_t`` its transpose, for the backward): ``x (N, in)`` -> ``(N, out)``. ``mean_x``: that mean
    already taken (for the constant input features, computed once per graph).
    """

    def forward(self, x: Tensor, mean_adj: Tensor, mean_adj_t: Tensor,  # type: ignore[override]
                mean_x: Tensor | None = None) -> Tensor:
        aggregated = propagate(mean_adj, x, mean_adj_t) if mean_x is None else mean_x
        return self.lin_l(aggregated) + self.lin_r(x)
