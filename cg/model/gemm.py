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

import torch
import torch.nn.functional as F
from torch import Tensor


def onednn_available(x: Tensor) -> bool:
    """Whether oneDNN can run ``x``'s product: a CPU float32 tensor and a torch built with it."""
    return (x.device.type == "cpu" and x.dtype == torch.float32 and torch.backends.mkldnn.is_available()
            and hasattr(torch.ops.mkldnn, "_linear_pointwise"))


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
            grad_w = grad.t() @ x if x_t is None else _onednn(x_t, grad.t(), None).t()
        if ctx.has_bias and ctx.needs_input_grad[2]:
            grad_b = grad.sum(0)
        return grad_x, grad_w, grad_b, None, None


def linear(x: Tensor, weight: Tensor, bias: Tensor | None = None, x_t: Tensor | None = None,
           negative_slope: float | None = None) -> Tensor:
    """``F.linear``: ``x (N, in)``, ``weight (out, in)``, ``bias (out,)`` -> ``(N, out)``; with
    ``negative_slope > 0``, ``F.leaky_relu`` of it, computed in the GEMM's epilogue (no second pass).

    On oneDNN for 2-d CPU float32 input (see :func:`onednn_available`), on ``F.linear`` otherwise.
    ``x_t``: ``x.T`` contiguous, for a constant ``x`` used every step (the caller keeps it); with it
    the weight gradient runs on oneDNN too.
    """
    if negative_slope is not None and not negative_slope > 0:
        raise ValueError(f"negative_slope must be > 0 (the gradient reads signs from the output), got {negative_slope}")
    if x.dim() == 2 and onednn_available(x):
        return _OneDnnLinear.apply(x.contiguous(), weight, bias, x_t, negative_slope)
    out = F.linear(x, weight, bias)
    return out if negative_slope is None else F.leaky_relu(out, negative_slope)
