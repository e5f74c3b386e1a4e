"""The normalised adjacency as dense diagonal blocks plus a sparse rest.

At paper scale ~90 % of the adjacency's entries are same-room edges (type 3): every pair of object
nodes whose true room is the same, i.e. one clique per room. Grouping the nodes by room turns those
cliques (with the same-object and self edges, which lie inside them too) into 17 dense diagonal
blocks, and a dense block product runs at GEMM speed where the CSR product is bound by memory
traffic. Only the object-room edges stay sparse. The weights of the cliques are random (U(0.5, 0.7)
per edge), so the blocks are dense but not low rank; the split is exact, not an approximation.
"""
from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from dataclasses import dataclass

import torch
from torch import Tensor

from cg.graph.adjacency import csr_transpose, int32_csr

MIN_BLOCK = 64  # nodes: a smaller group's block costs more in product calls than it saves


def _own_dtypes(product):
    """Autocast off in ``product(adj, ...)`` on ``adj``'s device: the products choose their dtypes (see
    :meth:`BlockAdjacency.to`), and CPU autocast would cast the sparse rest to bfloat16 too, which torch
    cannot multiply on CPU."""

    @functools.wraps(product)
    def wrapper(adj: BlockAdjacency, *args, **kwargs):
        with torch.autocast(adj.rest.device.type, enabled=False):
            return product(adj, *args, **kwargs)
    return wrapper


@dataclass(frozen=True)
class BlockAdjacency:
    """``A = P^T blockdiag(B_1..B_G) P + R``: ``P`` orders the nodes so each group is contiguous, ``R`` a CSR rest.

    ``order (N,)`` node ids in that order and ``inverse`` its inverse permutation: both ``None`` when
    every group is contiguous in node order already (``cg.graph.build.clique_order`` builds graphs so),
    and a product then needs no gathers; ``starts`` where each block begins in that order (block ``g``
    spans ``starts[g]:starts[g] + len(B_g)``; rows in no block get only ``R``); ``blocks_t`` the ``B_g^T``
    laid out row-major (the same tensors for symmetric blocks, as CLIPGraphs' are: a GEMM reading a
    transposed operand runs ~10 % slower here); ``rest`` / ``rest_t`` the CSR of ``R`` and of ``R^T``.
    ``adj @ h`` for ``h (N, C)`` gives ``(N, C)`` with a gradient for ``h``; :meth:`matmul_rows` some rows of it.
    """

    order: Tensor | None
    inverse: Tensor | None
    starts: tuple[int, ...]
    blocks: tuple[Tensor, ...]
    blocks_t: tuple[Tensor, ...]
    rest: Tensor
    rest_t: Tensor

    @property
    def shape(self) -> tuple[int, int]:
        return self.rest.shape

    @property
    def dtype(self) -> torch.dtype:
        """The dtype the dense blocks multiply in (the rest's when there are none)."""
        return self.blocks[0].dtype if self.blocks else self.rest.dtype

    def to(self, dtype: torch.dtype | None = None, *, device: torch.device | str | None = None) -> BlockAdjacency:
        """The same operator with its dense blocks stored in ``dtype``: products then run in it (``h`` cast to
        it; bfloat16: the CPU's matrix units, float32 accumulation) and return it, the sparse rest's
        product staying in the rest's dtype (torch has no bfloat16 sparse product on CPU) and added in.
        With ``device``, every tensor of it on that device (``None``: where they are)."""
        moved = lambda t: None if t is None else t.to(device=device)
        blocks = tuple(b.to(device=device, dtype=dtype) for b in self.blocks)
        blocks_t = tuple(low if t is b else t.to(device=device, dtype=dtype)
                         for b, t, low in zip(self.blocks, self.blocks_t, blocks))
        return dataclasses.replace(self, order=moved(self.order), inverse=moved(self.inverse), blocks=blocks,
                                   blocks_t=blocks_t, rest=moved(self.rest), rest_t=moved(self.rest_t))

    @classmethod
    def from_csr(cls, adj: Tensor, groups: Tensor | None = None, min_density: float = 0.25,
                 min_size: int = MIN_BLOCK, cliques: Mapping[int, Tensor] | None = None) -> BlockAdjacency:
        """Split the ``(N, N)`` CSR ``adj`` by ``groups (N,)`` (a group id per node, ``-1`` for none;
        ``None``: no groups), plus ``cliques``: group id -> ``(m, m)`` entries of that group's ``m`` nodes
        (ascending node ids) that are not in ``adj`` (the graph is ``adj`` plus them).

        A group's block is kept dense when it has at least ``min_size`` nodes (below that, a product per
        block costs more in calls than it saves) and at least ``min_density`` of its entries are non-zero
        (a sparse block, e.g. with ``edges=no_same_room``, would only waste a dense product), or when
        ``cliques`` has it; its entries go to the rest otherwise. Entries that are exactly zero are
        dropped from the rest. Without any dense block this is the CSR with its transpose kept, and a
        product is one sparse product.
        """
        n, cliques = adj.shape[0], cliques or {}
        groups = torch.full((n,), -1) if groups is None else groups
        if groups.shape != (n,):
            raise ValueError(f"groups must have shape ({n},), got {tuple(groups.shape)}")
        coo = adj.to_sparse_coo().coalesce()
        (row, col), value = coo.indices(), coo.values()
        same = (groups[row] == groups[col]) & (groups[row] >= 0)
        ids, sizes = torch.unique(groups[groups >= 0], return_counts=True)
        inner = torch.bincount(groups[row[same]], minlength=int(groups.max()) + 1 if n else 0)
        dense = sorted(g for g, s in zip(ids.tolist(), sizes.tolist())
                       if g in cliques or s >= min_size and inner[g] >= min_density * s ** 2)
        key = torch.where(torch.isin(groups, torch.tensor(dense, dtype=groups.dtype)), groups, -1)
        order, position = _contiguous_order(key, dense)
        in_block = same & (key[row] >= 0)
        starts, blocks = [], []
        for g in dense:
            members = position[key == g]
            start, size = int(members.min()), len(members)
            pick = in_block & (key[row] == g)
            block = value.new_zeros(size, size) if g not in cliques else _checked(cliques[g], size, g).clone()
            block[position[row[pick]] - start, position[col[pick]] - start] += value[pick]
            starts.append(start)
            blocks.append(block)
        keep = ~in_block & (value != 0)  # e.g. clamped type-5 edges: nothing to multiply
        rest = torch.sparse_coo_tensor(torch.stack([row[keep], col[keep]]), value[keep], (n, n),
                                       check_invariants=False)  # indices come from a valid matrix
        rest = int32_csr(rest.coalesce())
        inverse = None if order is None else position
        blocks_t = tuple(b if torch.equal(b, b.T) else b.T.contiguous() for b in blocks)
        return cls(order, inverse, tuple(starts), tuple(blocks), blocks_t, rest, csr_transpose(rest))

    def __matmul__(self, h: Tensor) -> Tensor:
        return _BlockMatmul.apply(self, h)

    @_own_dtypes
    def product(self, h: Tensor, transpose: bool = False) -> Tensor:
        """``A @ h`` (or ``A^T @ h``) without autograd: ``(N, C) -> (N, C)``, in the blocks' dtype."""
        out = (self.rest_t if transpose else self.rest) @ h.to(self.rest.dtype)  # fresh: the blocks add into it
        h = h.to(self.dtype)
        sorted_h = h if self.order is None else h.index_select(0, self.order)
        blocks = self.blocks_t if transpose else self.blocks
        return self._add_blocks(out, ((s, b, sorted_h[s:s + len(b)]) for s, b in zip(self.starts, blocks)), self.dtype)

    def _add_blocks(self, out: Tensor, products, dtype: torch.dtype) -> Tensor:
        """``out (N, C)`` plus, for each ``(start, lhs, rhs)`` of ``products`` (in ``dtype``), ``lhs @ rhs`` added
        into the rows ``start:start + len(lhs)`` of the blocks' order, mapped back to node order; in ``dtype``.

        Each product accumulates in place (``addmm_``): no per-block buffers, concatenation or sum; into
        ``out`` itself (or its one cast to ``dtype``) when the blocks are in its order."""
        direct = self.order is None
        acc = out.to(dtype) if direct else out.new_zeros(out.shape, dtype=dtype)
        for start, lhs, rhs in products:
            acc[start:start + len(lhs)].addmm_(lhs, rhs)
        return acc if direct else acc.index_select(0, self.inverse).add_(out)

    def matmul_rows(self, h: Tensor, rows: Tensor) -> Tensor:
        """``(A @ h)[rows]`` with a gradient for ``h``, at the cost of those rows only: ``h (N, C)``,
        ``rows (S,)`` node ids (any order, repeats allowed) -> ``(S, C)``. A network whose loss reads a
        few rows after its last propagation needs no more of that propagation, forward or backward."""
        return _RowsMatmul.apply(self, _RowPlan.of(self, rows), h)

    def to_dense(self) -> Tensor:
        return self.product(torch.eye(self.shape[1], dtype=self.rest.dtype, device=self.rest.device))


@dataclass(frozen=True)
class _RowPlan:
    """Where ``rows`` fall in a ``BlockAdjacency``: ``ids`` the rows sorted by their position in the
    blocks' order, ``unsort`` the permutation back to the caller's order (``None``: already sorted),
    and per dense block the span ``(a, b)`` of ``ids`` inside it and those rows of the block ``(b - a, size)``
    (gathered once: the forward and the backward product both read them), in the rest's dtype: the row
    counts change every step, and oneDNN's bfloat16 GEMM compiles a kernel for each new shape (~5 ms
    apiece here, 35 of them a step) where float32 on MKL takes the few such rows at ~0.05 ms."""

    ids: Tensor
    unsort: Tensor | None
    spans: tuple[tuple[int, int], ...]
    block_rows: tuple[Tensor, ...]

    @classmethod
    def of(cls, adj: BlockAdjacency, rows: Tensor) -> _RowPlan:
        position = rows if adj.inverse is None else adj.inverse[rows]
        unsort = None
        if not bool((position[1:] >= position[:-1]).all()):
            position, perm = torch.sort(position)
            rows, unsort = rows[perm], torch.argsort(perm)
        starts = torch.tensor(adj.starts, dtype=position.dtype, device=position.device)
        ends = starts + torch.tensor([len(b) for b in adj.blocks], dtype=position.dtype, device=position.device)
        # the blocks are disjoint position ranges, so each one's rows are one span of the sorted positions
        spans = tuple(zip(torch.searchsorted(position, starts).tolist(), torch.searchsorted(position, ends).tolist()))
        block_rows = tuple(block[position[a:b] - start].to(adj.rest.dtype)
                           for (a, b), start, block in zip(spans, adj.starts, adj.blocks))
        return cls(rows, unsort, spans, block_rows)


@_own_dtypes
def _rows_product(adj: BlockAdjacency, plan: _RowPlan, h: Tensor) -> Tensor:
    """``(A @ h)[plan's rows]``: ``(N, C) -> (S, C)``, in the rest's dtype (see :class:`_RowPlan`)."""
    h = h.to(adj.rest.dtype)
    # the rest is a few thousand entries per thousand nodes: its full product costs less than picking rows
    out = (adj.rest @ h)[plan.ids]
    sorted_h = h if adj.order is None else h[adj.order]
    for (a, b), picked, start in zip(plan.spans, plan.block_rows, adj.starts):
        if b > a:
            out[a:b].addmm_(picked, sorted_h[start:start + picked.shape[1]])
    return out if plan.unsort is None else out[plan.unsort]


def _rows_product_t(adj: BlockAdjacency, plan: _RowPlan, grad: Tensor) -> Tensor:
    """``A[plan's rows]^T @ grad``: ``(S, C) -> (N, C)``, the gradient of :func:`_rows_product`."""
    grad = grad.to(adj.rest.dtype)
    grad = grad if plan.unsort is None else torch.empty_like(grad).index_copy_(0, plan.unsort, grad)
    spread = grad.new_zeros(adj.shape[0], grad.shape[1]).index_put_((plan.ids,), grad, accumulate=True)
    products = ((start, picked.T, grad[a:b]) for (a, b), picked, start in zip(plan.spans, plan.block_rows, adj.starts)
                if b > a)
    return adj._add_blocks(adj.rest_t @ spread, products, grad.dtype)


class _RowsMatmul(torch.autograd.Function):
    @staticmethod
    def forward(ctx, adj: BlockAdjacency, plan: _RowPlan, h: Tensor) -> Tensor:  # type: ignore[override]
        ctx.adj, ctx.plan = adj, plan
        return _rows_product(adj, plan, h)

    @staticmethod
    def backward(ctx, grad: Tensor) -> tuple[None, None, Tensor]:  # type: ignore[override]
        return None, None, _rows_product_t(ctx.adj, ctx.plan, grad.contiguous())


class _BlockMatmul(torch.autograd.Function):
    @staticmethod
    def forward(ctx, adj: BlockAdjacency, h: Tensor) -> Tensor:  # type: ignore[override]
        ctx.adj = adj
        return adj.product(h)

    @staticmethod
    def backward(ctx, grad: Tensor) -> tuple[None, Tensor]:  # type: ignore[override]
        return None, ctx.adj.product(grad, transpose=True)


def _checked(block: Tensor, size: int, group: int) -> Tensor:
    if block.shape != (size, size):
        raise ValueError(f"clique of group {group} has shape {tuple(block.shape)}, but the group has {size} nodes")
    return block


def _contiguous_order(key: Tensor, dense: list[int]) -> tuple[Tensor | None, Tensor]:
    """``(order, position)``: ``order`` sorts the nodes by ``key`` (``None`` when each dense group's
    nodes are contiguous already: then gathers would copy every product's input and output for
    nothing) and ``position (N,)`` is each node's index in the order the blocks use."""
    n = len(key)
    if all(int(idx[-1] - idx[0]) + 1 == len(idx) for idx in ((key == g).nonzero().flatten() for g in dense)):
        return None, torch.arange(n)
    order = torch.argsort(key, stable=True)
    position = torch.empty_like(order)
    position[order] = torch.arange(n)
    return order, position

