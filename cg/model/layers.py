"""Graph convolution over a precomputed normalised adjacency (Kipf & Welling, https://arxiv.org/abs/1609.02907)."""
from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

from cg.graph.adjacency import csr_transpose
from cg.graph.blocks import BlockAdjacency
from cg.model.gemm import linear


class _CsrMatmul(torch.autograd.Function):
    """``adj @ h`` for a constant CSR ``adj``; backward multiplies by a given CSR transpose.

    Torch's own backward for sparse @ dense re-transposes ``adj`` on every call,
    which at paper scale costs 10-50x the forward product.
    """

    @staticmethod
    def forward(ctx, adj: Tensor, adj_t: Tensor | None, h: Tensor) -> Tensor:  # type: ignore[override]
        ctx.adj, ctx.adj_t = adj, adj_t
        with torch.autocast(h.device.type, enabled=False):  # no bfloat16 sparse product on CPU: adj's dtype decides
            return adj @ h.to(adj.dtype)

    @staticmethod
    def backward(ctx, grad: Tensor) -> tuple[None, None, Tensor]:  # type: ignore[override]
        adj_t = ctx.adj_t if ctx.adj_t is not None else csr_transpose(ctx.adj)
        return None, None, adj_t @ grad


def pick_rows(t: Tensor, rows: Tensor | None) -> Tensor:
    """``t[rows]`` ``(S, C)`` of ``t (N, C)`` (all of ``t`` where ``rows`` is None), as ``index_select``: whole
    rows copied, and added in the backward, where ``t[rows]`` goes element by element (~5x slower both ways for
    1024-d rows; the same sums in the same order)."""
    return t if rows is None else t.index_select(0, rows)


def propagate(adj: Tensor, h: Tensor, adj_t: Tensor | None = None, rows: Tensor | None = None) -> Tensor:
    """``adj @ h`` with a gradient for ``h`` only: ``(N, M) @ (M, C) -> (N, C)``; with ``rows (S,)`` node
    ids, ``(adj @ h)[rows]`` ``(S, C)`` (a :class:`~cg.graph.blocks.BlockAdjacency` computes only those).

    ``adj`` is a CSR tensor (fast path, see :func:`cg.graph.adjacency.gcn_normalized_adjacency`)
    or anything with a differentiable ``@`` (a :class:`cg.graph.blocks.BlockAdjacency`, a dense
    reference). ``adj_t`` is the
    CSR of ``adj.T`` (``adj`` itself when symmetric); without it a CSR backward
    transposes ``adj`` each call - correct, but slow.
    """
    if rows is not None:
        if isinstance(adj, BlockAdjacency):
            return adj.matmul_rows(h, rows)
        return pick_rows(propagate(adj, h, adj_t), rows)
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

    def forward(self, x: Tensor, adj: Tensor | None, adj_t: Tensor | None = None, x_t: Tensor | None = None,
                rows: Tensor | None = None, negative_slope: float | None = None) -> Tensor:
        """``x (N, in)``, ``adj (N, N)`` from ``gcn_normalized_adjacency`` -> ``(N, out)``, or with
        ``rows (S,)`` node ids ``(S, out)``: those rows of it, computed alone; with ``negative_slope``,
        passed through ``leaky_relu``.

        ``adj_t``: CSR of ``adj.T`` - ``adj`` itself for a symmetric graph (CLIPGraphs'
        is), ``csr_transpose(adj)`` otherwise; left out, each backward transposes ``adj``.
        ``adj=None``: ``x`` is already propagated (``propagate(adj, features)``, computed
        once for constant input features), since ``adj (x W^T) = (adj x) W^T``; ``x_t``, that constant
        ``x`` transposed and contiguous, speeds up the weight gradient (see :func:`cg.model.gemm.linear`).
        """
        if adj is None:  # one GEMM: the bias and the activation run in its epilogue
            x, x_t = (x, x_t) if rows is None else (pick_rows(x, rows), None)
            return linear(x, self.lin.weight, self.bias, x_t, negative_slope)
        h = propagate(adj, linear(x, self.lin.weight), adj_t, rows)
        h = h if self.bias is None else h + self.bias.to(h.dtype)  # a bfloat16 product stays bfloat16
        return h if negative_slope is None else F.leaky_relu(h, negative_slope)

    def extra_repr(self) -> str:
        return f"{self.in_channels}, {self.out_channels}, bias={self.bias is not None}"


class Dropout(torch.nn.Dropout):
    """``nn.Dropout`` (inverted: keep with probability ``1 - p``, scale kept values by ``1 / (1 - p)``)
    whose keep mask costs 16 random bits per element instead of a float draw: one 64-bit draw gives
    four elements. At paper scale ``bernoulli_`` took a fifth of a GCN epoch and ``rand`` a tenth.

    ``p`` is used rounded to a multiple of ``2**-16`` (0.4 becomes 0.399994), and the scale is the
    exact ``1 / (1 - p_rounded)``, so the expectation of every element is unchanged. Kept values are
    scaled in float32 and rounded once to ``x``'s dtype (a bfloat16 multiplier would round the scale
    1.66665 of p = 0.4 to 1.6641 first, shrinking every kept value by 0.16 %).
    Shapes and dtype: any, unchanged.
    """

    def forward(self, x: Tensor) -> Tensor:
        if not self.training or self.p == 0:
            return x
        if self.p == 1:
            return torch.zeros_like(x)
        return _Masked.apply(x, *keep_mask(x, self.p))


class _Masked(torch.autograd.Function):
    """``x * keep * scale`` and its gradient ``grad * keep * scale``, the mask converted to ``x``'s dtype once:
    multiplying by the bool mask converts it on every call, forward and backward, and torch converts bool
    ~5x slower than the same bytes read as uint8 (0.5 vs 0.1 ms for a paper-scale conv1 output).
    In float32 the scale is folded into the mask (``x * scale`` rounds once either way); in other dtypes it
    multiplies apart, in float32 arithmetic (see :class:`Dropout`)."""

    @staticmethod
    def forward(ctx, x: Tensor, keep: Tensor, scale: float) -> Tensor:  # type: ignore[override]
        mask = keep.view(torch.uint8).to(x.dtype)
        if x.dtype == torch.float32:
            mask, scale = mask.mul_(scale), None
        ctx.scale = scale
        ctx.save_for_backward(mask)
        return _scaled(x * mask, ctx.scale)  # x * 1 and x * 0 are exact: one rounding, the scale's

    @staticmethod
    def backward(ctx, grad: Tensor) -> tuple[Tensor, None, None]:  # type: ignore[override]
        (mask,) = ctx.saved_tensors
        return _scaled(grad * mask, ctx.scale), None, None


def _scaled(x: Tensor, scale: float | None) -> Tensor:
    return x if scale is None else x.mul_(scale)


def keep_mask(x: Tensor, p: float) -> tuple[Tensor, float]:
    """Inverted dropout's ``(keep, scale)``: ``keep`` a bool tensor of ``x``'s shape, True with probability
    ``1 - q`` where ``q = round(p * 2**16) / 2**16``, and ``scale = 1 / (1 - q)``; its randomness comes from
    torch's default generator (:func:`random_words`)."""
    n, levels = x.numel(), 1 << 16
    dropped = round(p * levels)
    # uniform 64-bit words are uniform in every bit, so each int16 view is uniform in [-2**15, 2**15)
    bits = random_words((n + 3) // 4, x.device).view(torch.int16)[:n].view(x.shape)
    return bits >= dropped - levels // 2, levels / (levels - dropped)


def random_words(count: int, device: torch.device) -> Tensor:
    """``(count,)`` uniform int64 words, reproducible under ``torch.manual_seed``.

    On CPU they come from numpy's SFC64 seeded by one 64-bit draw of torch's default generator: torch's
    CPU generator (mt19937, one thread) takes twice as long, ~1 ms of a paper-scale epoch. Elsewhere
    from the device's own torch generator.
    """
    if device.type != "cpu":
        return _torch_words(count, device)
    seed = int(_torch_words(1, device)) % (1 << 64)
    return torch.from_numpy(np.random.SFC64(seed).random_raw(count).view(np.int64))


def _torch_words(count: int, device: torch.device) -> Tensor:
    return torch.empty(count, dtype=torch.int64, device=device).random_(-(1 << 63), None)  # the full int64 range
