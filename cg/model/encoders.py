"""Graph encoders: node features ``(n, d)`` -> embeddings ``(n, out)``, each a ``model=`` option.

Every encoder takes the same PyG ``Data`` (``x``, ``edge_index``, ``edge_weight``, and ``adj``,
the GCN-normalised sparse adjacency computed once per graph), so swapping ``model=`` changes nothing
else. ``MLPEncoder`` ignores the edges: it is the ablation that asks whether the graph matters.
``needs_edge_list``: whether the encoder reads ``edge_index``; those that read only ``adj`` say no, and
their graphs keep large same-room cliques out of any edge list (``cg.graph.build.build_graph``).
"""
from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import torch
import torch.nn.functional as F
from torch import nn

from cg.model.gemm import float32_rows
from cg.model.layers import Dropout, PrecomputedGCNConv, pick_rows

if TYPE_CHECKING:
    from torch_geometric.data import Data


def _neighbours():
    """``cg.model.neighbours``, imported at GAT's or SAGE's first use: its layers subclass PyG's, and PyG imports
    ``torch._dynamo`` (~2 s), which every other command would pay."""
    from cg.model import neighbours

    return neighbours


def _number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _of_graph(data: Data, name: str, build: Callable[[Data], object]) -> object:
    """``data[name]``, built by ``build(data)`` the first time an encoder asks and kept on the graph: what a
    layer derives from the graph alone (never from parameters) is computed once per graph, not per forward."""
    if name not in data:
        data[name] = build(data)
    return data[name]


def _on_rows(module: nn.Module, x: torch.Tensor, rows: torch.Tensor | None) -> torch.Tensor:
    """``module(x)``; when ``x`` holds the sampled ``rows``, in float32 (:func:`~cg.model.gemm.float32_rows`)."""
    with float32_rows(rows, x):
        return module(x if rows is None else x.float())


class _Stack(nn.Module):
    """Layers ``d -> hidden[0] -> ... -> hidden[-1]`` with LeakyReLU and dropout, then a linear head.

    With ``residual=True`` the output is ``x + head(...)`` (so ``out_dim`` must equal ``in_dim``) and the
    head starts at zero: the untrained network is the identity, i.e. exactly the zero-shot embedding,
    and training can only move away from it where validation rewards that.
    """

    needs_edge_list = False

    def __init__(self, in_dim: int, hidden: list[int], out_dim: int, dropout: float, negative_slope: float,
                 residual: bool = False):
        super().__init__()
        if any(not isinstance(width, int) or width < 1 for width in [*hidden, out_dim]):
            raise ValueError(f"model.net.hidden={list(hidden)}, out_dim={out_dim}: expected widths >= 1")
        if not _number(dropout) or not 0 <= dropout < 1:
            raise ValueError(f"model.net.dropout={dropout!r}: expected a probability in [0, 1)")
        if not _number(negative_slope):
            raise ValueError(f"model.net.negative_slope={negative_slope!r}: expected a number")
        if residual and out_dim != in_dim:
            raise ValueError(f"model.net.residual=true needs out_dim == in_dim, got {out_dim} != {in_dim}")
        widths = [in_dim, *hidden]
        self.convs = nn.ModuleList(self.layer(a, b) for a, b in zip(widths[:-1], widths[1:]))
        self.head = nn.Linear(widths[-1], out_dim)
        self.dropout = Dropout(dropout)
        self.act = nn.LeakyReLU(negative_slope)
        self.residual = residual
        if residual:
            nn.init.zeros_(self.head.weight)
            nn.init.zeros_(self.head.bias)

    def layer(self, in_dim: int, out_dim: int) -> nn.Module:
        raise NotImplementedError

    def propagate(self, conv: nn.Module, x: torch.Tensor, data: Data, rows: torch.Tensor | None = None) -> torch.Tensor:
        """``conv`` applied to ``x`` over the graph ``data``: ``(n, out)``, or ``(S, out)`` for ``rows (S,)``."""
        raise NotImplementedError

    def activated(self, conv: nn.Module, x: torch.Tensor, data: Data, rows: torch.Tensor | None = None) -> torch.Tensor:
        """``act(propagate(...))``: a layer's output before dropout (a subclass may compute it in one pass)."""
        return self.act(self.propagate(conv, x, data, rows))

    def forward(self, data: Data, rows: torch.Tensor | None = None) -> torch.Tensor:
        """``(n, out)`` embeddings, or with ``rows (S,)`` node ids ``(S, out)``: those rows only; the last
        layer computes just them (its propagation where the adjacency allows, then activation, dropout, head)."""
        x = data.x if self.convs else pick_rows(data.x, rows)
        for i, conv in enumerate(self.convs, 1):
            x = self.dropout(self.activated(conv, x, data, rows if i == len(self.convs) else None))
        out = _on_rows(self.head, x, rows)
        return pick_rows(data.x, rows) + out if self.residual else out


class GCNEncoder(_Stack):
    """The released CLIPGraphs architecture by default: GCNConv d->256->128->64, Linear 64->128."""

    def layer(self, in_dim, out_dim):
        return PrecomputedGCNConv(in_dim, out_dim)

    def activated(self, conv, x, data, rows=None):
        slope = self.act.negative_slope
        if x is data.x and slope > 0:  # conv1 is one GEMM on adj @ x (below): LeakyReLU runs in its epilogue
            return conv(data.adj_x, None, x_t=data.adj_x_t, rows=rows, negative_slope=slope)
        return super().activated(conv, x, data, rows)

    def propagate(self, conv, x, data, rows=None):
        if x is data.x:  # adj (x W) = (adj x) W, and adj x of the constant features was computed once
            return conv(data.adj_x, None, x_t=data.adj_x_t, rows=rows)
        return conv(x, data.adj, rows=rows)


class GATEncoder(_Stack):
    """Graph attention (PyG's ``GATConv``; the edge weights enter as a 1-d edge feature), computed densely
    (:class:`~cg.model.neighbours.DenseGATConv`)."""

    needs_edge_list = True

    def __init__(self, *args, heads: int = 1, **kwargs):
        if not isinstance(heads, int) or heads < 1:
            raise ValueError(f"model.net.heads={heads}: expected an integer >= 1")
        self.heads = heads
        super().__init__(*args, **kwargs)

    def layer(self, in_dim, out_dim):
        return _neighbours().DenseGATConv(in_dim, out_dim, heads=self.heads)

    def propagate(self, conv, x, data, rows=None):
        edges = _of_graph(data, "gat_edges",
                          lambda d: _neighbours().dense_edges(d.edge_index, d.edge_weight, d.num_nodes))
        return pick_rows(conv(x, edges), rows)


class SAGEEncoder(_Stack):
    """GraphSAGE with mean aggregation (PyG's ``SAGEConv``, unweighted: it takes no edge weights), the mean
    a product with the graph's mean operator (:class:`~cg.model.neighbours.MeanSAGEConv`)."""

    needs_edge_list = True

    def layer(self, in_dim, out_dim):
        return _neighbours().MeanSAGEConv(in_dim, out_dim)

    def propagate(self, conv, x, data, rows=None):
        mean, mean_t, mean_x = _of_graph(data, "sage_mean", lambda d: _neighbours().mean_operators(d.edge_index, d.x))
        return pick_rows(conv(x, mean, mean_t, mean_x if x is data.x else None), rows)


class MLPEncoder(_Stack):
    """The same widths with no message passing: each node is encoded on its own."""

    def layer(self, in_dim, out_dim):
        return nn.Linear(in_dim, out_dim)

    def propagate(self, conv, x, data, rows=None):
        return _on_rows(conv, pick_rows(x, rows), rows)  # no message passing: the rows depend on their own inputs only


class PropagationEncoder(nn.Module):
    """Ours: ``z = n(x) + a * n(Â^hops x)`` with ``n`` the L2 normalisation and one learned scalar ``a``.

    Queries at inference see only themselves (``Â = I``), so their direction stays their CLIP
    embedding; rooms in the training graph move toward the (weighted) centroid of their objects. At
    ``a = init_mix = 0`` this is zero-shot CLIP, so early stopping on val can only pick a mix that
    validation prefers. One parameter: it cannot overfit 110 training objects. ``in_dim`` is accepted
    for a uniform config and not used.
    """

    needs_edge_list = False

    def __init__(self, in_dim: int, hops: int = 1, init_mix: float = 0.0):
        super().__init__()
        if not isinstance(hops, int) or hops < 1:
            raise ValueError(f"model.net.hops={hops!r}: expected an integer >= 1 (hops=0 is method=zero_shot)")
        self.hops = hops
        self.mix = nn.Parameter(torch.tensor(float(init_mix)))

    def forward(self, data: Data, rows: torch.Tensor | None = None) -> torch.Tensor:
        """``(n, d)``, or ``(S, d)`` for the node ids ``rows (S,)``."""
        h = data.adj_x
        for _ in range(self.hops - 1):
            h = data.adj @ h
        z = F.normalize(data.x, dim=1) + self.mix * F.normalize(h, dim=1)
        return pick_rows(z, rows)


class RoomNodeEncoder(PropagationEncoder):
    """Ours: learnable room nodes over :class:`PropagationEncoder`, the output residual to CLIP:
    ``z = n(x) + a * n(Â^hops x) + offset[room]`` where ``offset (R, d)`` (zero at the start) moves each
    room node of the training graph (``data.room_slot``, -1 for object nodes) away from its CLIP text
    embedding. Untrained, this is zero-shot CLIP; queries (no room slot) keep their CLIP direction.
    ``train.weight_decay`` pulls the offsets back to 0, i.e. the rooms back to CLIP.
    """

    def __init__(self, in_dim: int, n_rooms: int = 17, hops: int = 1, init_mix: float = 0.0):
        super().__init__(in_dim, hops, init_mix)
        self.offset = nn.Parameter(torch.zeros(n_rooms, in_dim))

    def forward(self, data: Data, rows: torch.Tensor | None = None) -> torch.Tensor:
        """``(n, d)``, or ``(S, d)`` for the node ids ``rows (S,)``."""
        z = super().forward(data, rows)
        slot = getattr(data, "room_slot", None)
        if slot is None:  # queries alone: no room among them
            return z
        # one-hot rows (all zero for object nodes) times the offsets: its backward is one small product,
        # where indexing's deterministic backward costs tens of milliseconds a step
        with float32_rows(rows, z):
            one_hot = (pick_rows(slot, rows)[:, None] == torch.arange(len(self.offset))).to(z.dtype)
            return z + one_hot @ self.offset
