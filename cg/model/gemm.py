"""``x W^T + b`` on oneDNN's GEMM where torch has it, with its own gradient.

A paper-scale GCN epoch spends half its time in conv1's ``(4052, 1024) @ (1024, 256)`` products.
Torch runs float32 ``mm`` on MKL, whose kernels on AMD CPUs reach ~2/3 of oneDNN's speed for the
forward product and the input gradient (measured on the 2-core EPYC this project is benchmarked on;
``benchmarks/gcn_epoch.py`` shows the effect on whole epochs). oneDNN is torch's other CPU GEMM,
reached through ``torch.ops.mkldnn._linear_pointwise`` (the op torch's compiler emits for linear
layers); that op has no gradient, so this module gives it one. The weight gradient runs on
oneDNN when the caller keeps the input's transpose (a constant input), on MKL otherwise. Both
compute in float32: results agree with ``F.linear`` to float32 rounding, not bit for bit.
"""
from __future__ import annotations

from contextlib import AbstractContextManager, nullcontext
from functools import cache

import torch
import torch.nn.functional as F
from torch import Tensor


@cache
def bf16_gemm_native() -> bool:
    """Whether this CPU multiplies bfloat16 matrices in hardware, as oneDNN sees it. Without it, torch
    still multiplies bfloat16 under autocast, emulated and several times slower than float32."""
    check = getattr(torch.ops.mkldnn, "_is_mkldnn_bf16_supported", None)
    return bool(torch.backends.mkldnn.is_available() and check is not None and check())


def onednn_available(x: Tensor, dtype: torch.dtype | None = None) -> bool:
    """Whether oneDNN can run ``x``'s product in ``dtype`` (default ``x``'s): on CPU, with a torch built
    with it, in float32, or in bfloat16 where the CPU has it (:func:`bf16_gemm_native`: elsewhere oneDNN has
    no bfloat16 kernel and refuses the product)."""
    dtype = dtype or x.dtype
    return (x.device.type == "cpu" and torch.backends.mkldnn.is_available()
            and hasattr(torch.ops.mkldnn, "_linear_pointwise")
            and (dtype == torch.float32 or dtype == torch.bfloat16 and bf16_gemm_native()))


def compute_dtype(x: Tensor) -> torch.dtype:
    """The dtype ``x``'s products run in: autocast's where autocast is on for ``x``'s device, else ``x``'s own."""
    device = x.device.type
    return torch.get_autocast_dtype(device) if torch.is_autocast_enabled(device) else x.dtype


def float32_rows(rows: Tensor | None, x: Tensor) -> AbstractContextManager:
    """Autocast off for products over the sampled ``rows``, whose count changes every step: oneDNN's
    bfloat16 GEMM builds a kernel for each new shape (~2 ms apiece here), where float32 takes a few
    hundred rows in microseconds. Nothing changes without ``rows`` or outside autocast; under it the
    caller passes float32 operands (:func:`float32_rows` does not cast)."""
    if rows is None or not torch.is_autocast_enabled(x.device.type):
        return nullcontext()
    return torch.autocast(x.device.type, enabled=False)


def _onednn(x: Tensor, weight: Tensor, bias: Tensor | None, negative_slope: float | None = None) -> Tensor:
    epilogue = ("none", []) if negative_slope is None else ("leaky_relu", [negative_slope])
    return torch.ops.mkldnn._linear_pointwise(x, weight, bias, *epilogue, "")


class _OneDnnLinear(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x: Tensor, weight: Tensor, bias: Tensor | None, x_t: Tensor | None,  # type: ignore[override]
                negative_slope: float | None) -> Tensor:
        out = _onednn(x, weight, bias, negative_slope)
        ctx.save_for_backward(x, weight, x_t, None if negative_slope is None else out)
        ctx.has_bias, ctx.negative_slope = bias is not None, negative_slope
        return out

    @staticmethod
    def backward(ctx, grad: Tensor) -> tuple[Tensor | None, ...]:  # type: ignore[override]
        x, weight, x_t, out = ctx.saved_tensors
        grad = grad.contiguous()
        if ctx.negative_slope is not None:  # a positive slope keeps signs: the output says where the input was > 0
            grad = torch.ops.aten.leaky_relu_backward(grad, out, ctx.negative_slope, True)
        grad_x = grad_w = grad_b = None
        if ctx.needs_input_grad[0]:
            grad_x = _onednn(grad, weight.t().contiguous(), None)
        if ctx.needs_input_grad[1]:  # oneDNN wins only with x^T already contiguous: transposing costs more
            # (out, in) as the weight is laid out: a transposed gradient would be copied again by autograd
            grad_w = grad.t() @ x if x_t is None else _onednn(grad.t().contiguous(), x_t, None)
        if ctx.has_bias and ctx.needs_input_grad[2]:
            grad_b = grad.sum(0)
        return grad_x, grad_w, grad_b, None, None


def linear(x: Tensor, weight: Tensor, bias: Tensor | None = None, x_t: Tensor | None = None,
           negative_slope: float | None = None) -> Tensor:
    """``F.linear``: ``x (N, in)``, ``weight (out, in)``, ``bias (out,)`` -> ``(N, out)``; with
    ``negative_slope > 0``, ``F.leaky_relu`` of it, computed in the GEMM's epilogue (no second pass).

    On oneDNN for 2-d CPU input computed in a dtype it has here (:func:`onednn_available` of
    :func:`compute_dtype`; the operands are cast to it), on ``F.linear`` otherwise. ``x_t``: ``x.T``
    contiguous, for a constant ``x`` used every step (the caller keeps it, in the compute dtype); with it
    the weight gradient runs on oneDNN too.
    """
    if negative_slope is not None and not negative_slope > 0:
        raise ValueError(f"negative_slope must be > 0 (the gradient reads signs from the output), got {negative_slope}")
    dtype = compute_dtype(x)
    if x.dim() == 2 and onednn_available(x, dtype):
        bias = None if bias is None else bias.to(dtype)
        x_t = x_t if x_t is not None and x_t.dtype == dtype else None  # casting it per call would cost more than it saves
        return _OneDnnLinear.apply(x.to(dtype).contiguous(), weight.to(dtype), bias, x_t, negative_slope)
    out = F.linear(x, weight, bias)
    return out if negative_slope is None else F.leaky_relu(out, negative_slope)
