"""cg.model.gemm.linear: F.linear's values and gradients on oneDNN, and F.linear where oneDNN cannot run."""
from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

import cg.model.gemm
from cg.model.gemm import bf16_gemm_native, linear, onednn_available


def _inputs(bias: bool, x_grad: bool, dtype=torch.float32):
    generator = torch.Generator().manual_seed(0)
    x = torch.randn(37, 19, generator=generator, dtype=dtype).requires_grad_(x_grad)
    weight = torch.randn(11, 19, generator=generator, dtype=dtype, requires_grad=True)
    b = torch.randn(11, generator=generator, dtype=dtype, requires_grad=True) if bias else None
    return x, weight, b


def _run(fn, x, weight, b, upstream, **kwargs):
    for t in (x, weight, b):
        if t is not None:
            t.grad = None
    out = fn(x, weight, b, **kwargs)
    out.backward(upstream)
    return out.detach(), [None if t is None or t.grad is None else t.grad.clone() for t in (x, weight, b)]


def _reference(x, weight, b, negative_slope=None):
    out = F.linear(x, weight, b)
    return out if negative_slope is None else F.leaky_relu(out, negative_slope)


@pytest.mark.parametrize("bias", [True, False])
@pytest.mark.parametrize("x_grad", [True, False])
@pytest.mark.parametrize("keep_transpose", [True, False])
@pytest.mark.parametrize("negative_slope", [None, 0.2])
def test_matches_f_linear(bias: bool, x_grad: bool, keep_transpose: bool, negative_slope) -> None:
    assert onednn_available(torch.empty(1))  # the wheels this project pins ship oneDNN: the fast path is tested
    x, weight, b = _inputs(bias, x_grad)
    upstream = torch.randn(37, 11, generator=torch.Generator().manual_seed(1))
    kwargs = {"x_t": x.detach().t().contiguous()} if keep_transpose else {}
    ours, our_grads = _run(linear, x, weight, b, upstream, negative_slope=negative_slope, **kwargs)
    ref, ref_grads = _run(_reference, x, weight, b, upstream, negative_slope=negative_slope)
    assert negative_slope is None or (ref < 0).any()  # the activation's negative side is exercised
    assert torch.allclose(ours, ref, atol=1e-5)
    for mine, theirs in zip(our_grads, ref_grads):
        assert (mine is None) == (theirs is None)
        if mine is not None:
            assert mine.shape == theirs.shape and torch.allclose(mine, theirs, atol=1e-5)


@pytest.mark.parametrize("keep_transpose", [True, False])
def test_the_weight_gradient_comes_in_the_weights_layout(keep_transpose: bool) -> None:
    """Autograd copies a gradient whose strides differ from its parameter's into the parameter's layout, each
    step (~0.6 ms for conv1's (256, 1024) weight, ~8 % of a text-graph step): the product writes it in place."""
    x, weight, b = _inputs(True, False)
    kwargs = {"x_t": x.t().contiguous()} if keep_transpose else {}
    upstream = torch.randn(37, 11, generator=torch.Generator().manual_seed(1))
    (grad,) = torch.autograd.grad(linear(x, weight, b, **kwargs), weight, upstream)
    assert grad.stride() == weight.stride() and torch.allclose(grad, upstream.t() @ x, atol=1e-5)


@pytest.mark.parametrize("native", [True, False])
def test_bf16_under_autocast_runs_on_either_path_and_matches_f_linear(native: bool, monkeypatch) -> None:
    """oneDNN's bfloat16 kernels exist only on CPUs with bfloat16 instructions (it refuses the product on an
    AVX2 CPU): elsewhere the product goes to F.linear, which torch emulates. Both paths on every CPU that has
    the first; the second on all, by saying the CPU has none."""
    if native and not bf16_gemm_native():
        pytest.skip(f"this CPU ({torch.backends.cpu.get_cpu_capability()}) has no bfloat16 instructions")
    monkeypatch.setattr(cg.model.gemm, "bf16_gemm_native", lambda: native)
    x, weight, b = _inputs(True, True)
    assert onednn_available(x, torch.bfloat16) is native and onednn_available(x)
    upstream = torch.randn(37, 11, generator=torch.Generator().manual_seed(1))
    with torch.autocast("cpu", dtype=torch.bfloat16):
        ours, our_grads = _run(linear, x, weight, b, upstream, negative_slope=0.2)
        ref, ref_grads = _run(_reference, x, weight, b, upstream, negative_slope=0.2)
    assert ours.dtype == ref.dtype == torch.bfloat16
    assert torch.allclose(ours.float(), ref.float(), rtol=2e-2, atol=2e-2)  # bfloat16 keeps ~3 digits
    assert all(g.dtype == torch.float32 and torch.allclose(g, r, rtol=2e-2, atol=5e-2)
               for g, r in zip(our_grads, ref_grads))


@pytest.mark.parametrize("negative_slope", [None, 0.2])
def test_float64_takes_f_linear_and_passes_gradcheck(negative_slope) -> None:
    x, weight, b = _inputs(True, True, dtype=torch.float64)
    assert not onednn_available(x)
    assert torch.equal(linear(x, weight, b, negative_slope=negative_slope), _reference(x, weight, b, negative_slope))
    assert torch.autograd.gradcheck(lambda *t: linear(*t, negative_slope=negative_slope), (x, weight, b))


@pytest.mark.parametrize("negative_slope", [0.0, -0.1])
def test_rejects_a_slope_whose_output_hides_the_sign(negative_slope) -> None:
    x, weight, b = _inputs(True, False)
    with pytest.raises(ValueError, match=f"negative_slope must be > 0.*got {negative_slope}"):
        linear(x, weight, b, negative_slope=negative_slope)
