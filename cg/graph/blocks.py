"""The normalised adjacency as dense diagonal blocks plus a sparse rest.

At paper scale ~90 % of the adjacency's entries are same-room edges (type 3): every pair of object
nodes whose true room is the same, i.e. one clique per room. Grouping the nodes by room turns those
cliques (with the same-object and self edges, which lie inside them too) into 17 dense diagonal
blocks, and a dense block product runs at GEMM speed where the CSR product is bound by memory
traffic. Only the object-room edges stay sparse. The weights of the cliques are random (U(0.5, 0.7)
per edge), so the blocks are dense but not low rank; the split is exact, not an approximation.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from cg.graph.adjacency import csr_transpose, int32_csr


@dataclass(frozen=True)
class BlockAdjacency:
    """``A = P^T blockdiag(B_1..B_G) P + R``: ``P`` sorts the nodes by group, ``R`` is a CSR rest.

    ``order (N,)`` node ids sorted by group (ungrouped first), ``inverse`` its inverse permutation: both
    ``None`` when the nodes are in that order already (``cg.graph.build.clique_order`` puts them so);
    ``starts`` where each block begins in sorted order (block ``g`` spans ``starts[g]:starts[g] + len(B_g)``,
    rows before ``starts[0]`` have no block); ``rest`` / ``rest_t`` the CSR of ``R`` and of ``R^T``.
    ``adj @ h`` for ``h (N, C)`` gives ``(N, C)`` with a gradient for ``h``.
    """

    order: Tensor | None
    inverse: Tensor | None
    starts: tuple[int, ...]
    blocks: tuple[Tensor, ...]
    rest: Tensor
    rest_t: Tensor

    @property
    def shape(self) -> tuple[int, int]:
        return self.rest.shape

    @classmethod
    def from_csr(cls, adj: Tensor, groups: Tensor | None = None, min_density: float = 0.25,
                 min_size: int = 64) -> BlockAdjacency:
        """Split the ``(N, N)`` CSR ``adj`` by ``groups (N,)`` (a group id per node, ``-1`` for none;
        ``None``: no groups).

        A group's block is kept dense when it has at least ``min_size`` nodes (below that, a product per
        block costs more in calls than it saves) and at least ``min_density`` of its entries are non-zero
        (a sparse block, e.g. with ``edges=no_same_room``, would only waste a dense product); its entries
        go to the rest otherwise. Entries that are exactly zero are dropped from the rest. Without any
        dense block this is the CSR with its transpose kept, and a product is one sparse product.
        """
        n = adj.shape[0]
        groups = torch.full((n,), -1) if groups is None else groups
        if groups.shape != (n,):
            raise ValueError(f"groups must have shape ({n},), got {tuple(groups.shape)}")
        coo = adj.to_sparse_coo().coalesce()
        (row, col), value = coo.indices(), coo.values()
        same = (groups[row] == groups[col]) & (groups[row] >= 0)
        ids, sizes = torch.unique(groups[groups >= 0], return_counts=True)
        inner = torch.bincount(groups[row[same]], minlength=int(groups.max()) + 1 if n else 0)
        dense = {int(g) for g, s in zip(ids, sizes) if s >= min_size and inner[g] >= min_density * int(s) ** 2}
        key = torch.where(torch.isin(groups, torch.tensor(sorted(dense), dtype=groups.dtype)), groups, -1)
        order = torch.argsort(key, stable=True)
        inverse = torch.empty_like(order)
        inverse[order] = torch.arange(n)
        in_block = same & (key[row] >= 0)
        starts, blocks = [], []
        for g in sorted(dense):
            members = (key[order] == g).nonzero().flatten()
            start, size = int(members[0]), len(members)
            pick = in_block & (key[row] == g)
            block = value.new_zeros(size, size)
            block[inverse[row[pick]] - start, inverse[col[pick]] - start] = value[pick]
            starts.append(start)
            blocks.append(block)
        keep = ~in_block & (value != 0)  # e.g. clamped type-5 edges: nothing to multiply
        rest = torch.sparse_coo_tensor(torch.stack([row[keep], col[keep]]), value[keep], (n, n),
                                       check_invariants=False)  # indices come from a valid matrix
        rest = int32_csr(rest.coalesce())
        if torch.equal(order, torch.arange(n)):  # the gathers would copy h twice per product for nothing
            order = inverse = None
        return cls(order, inverse, tuple(starts), tuple(blocks), rest, csr_transpose(rest))

    def __matmul__(self, h: Tensor) -> Tensor:
        return _BlockMatmul.apply(self, h)

    def product(self, h: Tensor, transpose: bool = False) -> Tensor:
        """``A @ h`` (or ``A^T @ h``) without autograd: ``(N, C) -> (N, C)``."""
        rest = (self.rest_t if transpose else self.rest) @ h
        if not self.blocks:
            return rest
        sorted_h = h if self.order is None else h[self.order]
        parts = [sorted_h.new_zeros(self.starts[0], h.shape[1])]  # ungrouped rows: no block
        for start, block in zip(self.starts, self.blocks):
            parts.append((block.T if transpose else block) @ sorted_h[start:start + len(block)])
        out = torch.cat(parts)
        return (out if self.inverse is None else out[self.inverse]) + rest

    def to_dense(self) -> Tensor:
        return self.product(torch.eye(self.shape[1], dtype=self.rest.dtype))


class _BlockMatmul(torch.autograd.Function):
    @staticmethod
    def forward(ctx, adj: BlockAdjacency, h: Tensor) -> Tensor:  # type: ignore[override]
        ctx.adj = adj
        return adj.product(h)

    @staticmethod
    def backward(ctx, grad: Tensor) -> tuple[None, Tensor]:  # type: ignore[override]
        return None, ctx.adj.product(grad, transpose=True)
