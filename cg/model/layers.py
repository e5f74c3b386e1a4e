"""Graph convolution over a precomputed normalised adjacency (Kipf & Welling, https://arxiv.org/abs/1609.02907)."""
from __future__ import annotations

import torch
from torch import Tensor

from cg.graph.adjacency import csr_transpose


class _CsrMatmul(torch.autograd.Function):
    """``adj @ h`` for a constant CSR ``adj``; backward multiplies by a given CSR transpose.

    Torch's own backward for sparse @ dense re-transposes ``adj`` on every call,
    which at paper scale costs 10-50x the forward product.
    """

    @staticmethod
    def forward(ctx, adj: Tensor, adj_t: Tensor | None, h: Tensor) -> Tensor:  # type: ignore[override]
        ctx.adj, ctx.adj_t = adj, adj_t
        return adj @ h

    @staticmethod
    def backward(ctx, grad: Tensor) -> tuple[None, None, Tensor]:  # type: ignore[override]
        adj_t = ctx.adj_t if ctx.adj_t is not None else csr_transpose(ctx.adj)
        return None, None, adj_t @ grad


def propagate(adj: Tensor, h: Tensor, adj_t: Tensor | None = None) -> Tensor:
    """``adj @ h`` with a gradient for ``h`` only: ``(N, M) @ (M, C) -> (N, C)``.

    ``adj`` is a CSR tensor (fast path, see :func:`cg.graph.adjacency.gcn_normalized_adjacency`)
    or anything with a differentiable ``@`` (a :class:`cg.graph.blocks.BlockAdjacency`, a dense
    reference). ``adj_t`` is the
    CSR of ``adj.T`` (``adj`` itself when symmetric); without it a CSR backward
    transposes ``adj`` each call - correct, but slow.
    """
    if getattr(adj, "layout", None) == torch.sparse_csr:
        return _CsrMatmul.apply(adj, adj_t, h)
    return adj @ h


class PrecomputedGCNConv(torch.nn.Module):
    r"""GCN layer :math:`H' = \hat A (H W^\top) + b` with :math:`\hat A` computed once per graph.

    Numerically PyG's ``GCNConv`` (https://arxiv.org/abs/1609.02907) applied with the
    same graph, but the normalisation ``D^{-1/2} (A [+ I]) D^{-1/2}`` is not redone per call.
    Parameters are named like ``GCNConv``'s (``lin.weight``, ``bias``), so its
    state dict loads by name; init is the same: Glorot-uniform weight, zero bias.

    Shapes: ``x (N, in_channels)``, ``adj (N, N)``, output ``(N, out_channels)``.
    """

    def __init__(self, in_channels: int, out_channels: int, bias: bool = True) -> None:
        super().__init__()
        self.in_channels, self.out_channels = in_channels, out_channels
        # skip_init: Linear's own Kaiming draw would be overwritten by reset_parameters anyway.
        self.lin = torch.nn.utils.skip_init(torch.nn.Linear, in_channels, out_channels, bias=False)
        if bias:
            self.bias = torch.nn.Parameter(torch.empty(out_channels))
        else:
            self.register_parameter("bias", None)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """Glorot-uniform ``lin.weight`` (PyG's ``glorot``), zero ``bias``."""
        torch.nn.init.xavier_uniform_(self.lin.weight)
        if self.bias is not None:
            torch.nn.init.zeros_(self.bias)

    def forward(self, x: Tensor, adj: Tensor | None, adj_t: Tensor | None = None) -> Tensor:
        """``x (N, in)``, ``adj (N, N)`` from ``gcn_normalized_adjacency`` -> ``(N, out)``.

        ``adj_t``: CSR of ``adj.T`` - ``adj`` itself for a symmetric graph (CLIPGraphs'
        is), ``csr_transpose(adj)`` otherwise; left out, each backward transposes ``adj``.
        ``adj=None``: ``x`` is already propagated (``propagate(adj, features)``, computed
        once for constant input features), since ``adj (x W^T) = (adj x) W^T``.
        """
        h = self.lin(x) if adj is None else propagate(adj, self.lin(x), adj_t)
        return h if self.bias is None else h + self.bias

    def extra_repr(self) -> str:
        return f"{self.in_channels}, {self.out_channels}, bias={self.bias is not None}"


class Dropout(torch.nn.Dropout):
    """``nn.Dropout`` with the keep mask drawn by ``torch.rand``: the same inverted dropout (keep with
    probability ``1 - p``, scale by ``1 / (1 - p)``), ~3x faster on CPU than ``bernoulli_``, which at
    paper scale took a fifth of a GCN epoch. Shapes: any, unchanged."""

    def forward(self, x: Tensor) -> Tensor:
        if not self.training or self.p == 0:
            return x
        if self.p == 1:
            return torch.zeros_like(x)
        keep = torch.rand_like(x).ge_(self.p).mul_(1.0 / (1.0 - self.p))  # in place: one buffer, not three
        return x * keep
