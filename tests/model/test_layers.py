"""PrecomputedGCNConv vs PyG GCNConv (outputs, gradients, state dicts) and a benchmark smoke run."""
from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path

import pytest
import torch
from torch_geometric.nn import GCNConv

from cg.graph.adjacency import csr_transpose, gcn_normalized_adjacency
from cg.model.layers import Dropout, PrecomputedGCNConv, keep_mask, propagate, random_words

BENCHMARK = Path(__file__).resolve().parents[2] / "benchmarks" / "gcn_epoch.py"


def _graph(symmetric: bool, seed: int = 0, n: int = 15, e: int = 50) -> tuple[torch.Tensor, torch.Tensor]:
    generator = torch.Generator().manual_seed(seed)
    edge_index = torch.randint(0, n, (2, e), generator=generator)
    weight = 0.1 + torch.rand(e, generator=generator)
    if symmetric:
        return torch.cat([edge_index, edge_index.flip(0)], dim=1), torch.cat([weight, weight])
    return edge_index, weight


def _pair(in_dim: int = 6, out_dim: int = 4, add_self_loops: bool = False, bias: bool = True):
    torch.manual_seed(0)
    reference = GCNConv(in_dim, out_dim, add_self_loops=add_self_loops, bias=bias)
    ours = PrecomputedGCNConv(in_dim, out_dim, bias=bias)
    ours.load_state_dict(reference.state_dict())
    if bias:  # PyG starts at zero bias; a random one makes the bias path testable.
        with torch.no_grad():
            reference.bias.normal_()
            ours.bias.copy_(reference.bias)
    return reference, ours


@pytest.mark.parametrize("add_self_loops", [False, True])
@pytest.mark.parametrize("symmetric", [False, True])
def test_output_and_gradients_match_gcnconv(add_self_loops: bool, symmetric: bool) -> None:
    edge_index, edge_weight = _graph(symmetric)
    reference, ours = _pair(add_self_loops=add_self_loops)
    adj = gcn_normalized_adjacency(edge_index, edge_weight, 15, add_self_loops=add_self_loops)
    adj_t = adj if symmetric else csr_transpose(adj)
    x_ref = torch.randn(15, 6, generator=torch.Generator().manual_seed(1)).requires_grad_()
    x_ours = x_ref.detach().clone().requires_grad_()
    out_ref, out_ours = reference(x_ref, edge_index, edge_weight), ours(x_ours, adj, adj_t)
    torch.testing.assert_close(out_ours, out_ref, rtol=1e-5, atol=1e-6)
    upstream = torch.randn_like(out_ref)
    out_ref.backward(upstream)
    out_ours.backward(upstream)
    torch.testing.assert_close(x_ours.grad, x_ref.grad, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(ours.lin.weight.grad, reference.lin.weight.grad, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(ours.bias.grad, reference.bias.grad, rtol=1e-5, atol=1e-6)


def test_backward_without_adj_t_transposes() -> None:
    edge_index, edge_weight = _graph(symmetric=False, seed=2)
    adj = gcn_normalized_adjacency(edge_index, edge_weight, 15)
    h = torch.randn(15, 3, requires_grad=True)
    upstream = torch.randn(15, 3)
    propagate(adj, h).backward(upstream)
    torch.testing.assert_close(h.grad, adj.to_dense().T @ upstream)


def test_propagate_gradcheck_double() -> None:
    edge_index, edge_weight = _graph(symmetric=False, seed=3, n=6, e=15)
    adj = gcn_normalized_adjacency(edge_index, edge_weight.double(), 6)
    h = torch.randn(6, 2, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda t: propagate(adj, t, csr_transpose(adj)), (h,))


def test_dense_adjacency_and_preprop_paths_agree() -> None:
    edge_index, edge_weight = _graph(symmetric=True, seed=4)
    adj = gcn_normalized_adjacency(edge_index, edge_weight, 15)
    _, ours = _pair()
    x = torch.randn(15, 6)
    sparse_out = ours(x, adj, adj)
    torch.testing.assert_close(ours(x, adj.to_dense()), sparse_out)
    torch.testing.assert_close(ours(propagate(adj, x), None), sparse_out, rtol=1e-5, atol=1e-6)


def test_negative_slope_is_leaky_relu_of_the_output_on_both_paths() -> None:
    edge_index, edge_weight = _graph(symmetric=True, seed=5)
    adj = gcn_normalized_adjacency(edge_index, edge_weight, 15)
    _, ours = _pair()
    x = torch.randn(15, 6)
    upstream = torch.randn(15, 4)
    grads = []
    for run in (lambda: ours(propagate(adj, x), None, negative_slope=0.2),  # fused into the GEMM
                lambda: ours(x, adj, adj, negative_slope=0.2),
                lambda: torch.nn.functional.leaky_relu(ours(x, adj, adj), 0.2)):
        ours.zero_grad()
        out = run()
        out.backward(upstream)
        grads.append((out.detach(), ours.lin.weight.grad.clone(), ours.bias.grad.clone()))
    assert (grads[-1][0] < 0).any()
    for fused in grads[:-1]:
        for mine, reference in zip(fused, grads[-1]):
            torch.testing.assert_close(mine, reference, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("bias", [True, False])
def test_gcnconv_state_dict_loads_by_name(bias: bool) -> None:
    torch.manual_seed(0)
    pyg = torch.nn.ModuleDict({"conv1": GCNConv(8, 5, bias=bias), "conv2": GCNConv(5, 3, bias=bias)})
    ours = torch.nn.ModuleDict({"conv1": PrecomputedGCNConv(8, 5, bias=bias), "conv2": PrecomputedGCNConv(5, 3, bias=bias)})
    state = pyg.state_dict()
    assert set(ours.state_dict()) == set(state)
    ours.load_state_dict(state, strict=True)
    assert torch.equal(ours["conv1"].lin.weight, pyg["conv1"].lin.weight)
    assert ours["conv1"].lin.weight.shape == (5, 8)


def test_init_is_glorot_weight_and_zero_bias() -> None:
    torch.manual_seed(0)
    layer = PrecomputedGCNConv(300, 100)
    bound = math.sqrt(6 / (300 + 100))
    assert layer.lin.weight.abs().max() <= bound
    assert layer.lin.weight.abs().max() > 0.95 * bound
    assert layer.lin.weight.std().item() == pytest.approx(bound / math.sqrt(3), rel=0.02)
    assert torch.equal(layer.bias, torch.zeros(100))


def test_benchmark_smoke(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    spec = importlib.util.spec_from_file_location("gcn_epoch", BENCHMARK)
    module = importlib.util.module_from_spec(spec)
    # dataclasses look their module up in sys.modules while the file executes.
    monkeypatch.setitem(sys.modules, "gcn_epoch", module)
    spec.loader.exec_module(module)
    records = module.main(["--smoke", "--scale", "1", "2", "--json", str(tmp_path / "out.json")])
    printed = capsys.readouterr().out
    for word in ("fp32", "bf16", "pyg", "dense", "s/epoch", "scale 2 vs 1", "peak RSS"):
        assert word in printed
    assert json.loads((tmp_path / "out.json").read_text()) == json.loads(json.dumps(records))
    assert [r["scale"] for r in records] == [1, 2] and records[1]["nodes"] == 2 * 6 * 3 + 3
    for record in records:
        assert set(record["max_diff_vs_pyg"]) == {"fp32", "csr", "dense"}
        assert max(record["max_diff_vs_pyg"].values()) <= 1e-7  # as the README says and 0 < record["bf16_rel_diff"] <= 0.05
        assert all(record[key] > 0 for key in ("harness_fp32_s", "harness_bf16_s", "pyg_s", "peak_rss_mb"))
    # references that would not fit the memory budget are not run, and say so
    small = module.main(["--smoke", "--memory-gb", "0"])[0]
    assert small["pyg_s"] is None and small["csr_s"] is None and small["max_diff_vs_pyg"] == {}


def test_dropout_keeps_with_probability_one_minus_p_and_scales() -> None:
    torch.manual_seed(0)
    layer, x = Dropout(0.4), torch.ones(200, 500, requires_grad=True)
    y = layer(x)
    kept = y != 0
    assert kept.float().mean().item() == pytest.approx(0.6, abs=0.005)
    # p is used as 26214 / 2**16, and the scale is exactly its inverse keep rate: E[y] = x
    assert torch.equal(y[kept], torch.full_like(y[kept], 65536 / (65536 - 26214)))
    assert y.mean().item() == pytest.approx(1.0, abs=0.01)
    y.sum().backward()
    assert torch.equal(x.grad, y.detach())  # d(x * keep)/dx = keep
    assert torch.equal(layer.eval()(x), x)


@pytest.mark.parametrize("p", [0.0, 1.0])
def test_dropout_edge_probabilities(p: float) -> None:
    x = torch.randn(5, 7)
    assert torch.equal(Dropout(p).train()(x), x if p == 0 else torch.zeros_like(x))


@pytest.mark.parametrize("p", [0.1, 0.5, 0.9])
def test_keep_mask_rate_and_independence(p: float) -> None:
    torch.manual_seed(1)
    keep = keep_mask(torch.empty(1001, 203), p)[0]  # numel not a multiple of 4: the last draw is cut
    assert keep.float().mean().item() == pytest.approx(1 - p, abs=0.005)
    # the four 16-bit elements of one 64-bit draw are independent: neighbours kept together at (1-p)^2
    both = (keep.flatten()[:-1] & keep.flatten()[1:]).float().mean().item()
    assert both == pytest.approx((1 - p) ** 2, abs=0.005)


def test_keep_mask_is_boolean_with_the_exact_scale_and_follows_the_global_seed() -> None:
    x = torch.empty(64, 33, dtype=torch.float16)
    torch.manual_seed(3)
    first, scale = keep_mask(x, 0.5)
    torch.manual_seed(3)
    assert first.dtype == torch.bool and first.shape == x.shape and torch.equal(first, keep_mask(x, 0.5)[0])
    assert scale == 2.0 and keep_mask(x, 0.4)[1] == 65536 / (65536 - 26214)
    assert not torch.equal(first, keep_mask(x, 0.5)[0])  # the generator moved on: the next mask is a new draw


def test_bfloat16_dropout_rounds_the_product_not_the_scale() -> None:
    torch.manual_seed(0)
    x = torch.randn(400, 500).bfloat16()
    y = Dropout(0.4)(x)
    scale = 65536 / (65536 - round(0.4 * 65536))  # 1.66665; in bfloat16 it would be 1.6641, 0.16 % low
    kept = y != 0
    assert y.dtype == torch.bfloat16
    assert float(kept.float().mean()) == pytest.approx(0.6, abs=0.005)
    assert torch.equal(y[kept], (x.float() * scale).bfloat16()[kept])


@pytest.mark.parametrize("dtype", [torch.float32, torch.bfloat16])
def test_dropout_is_the_masked_product_rounded_once_forward_and_backward(dtype: torch.dtype) -> None:
    x = torch.randn(300, 70).to(dtype).requires_grad_()
    upstream = torch.randn(300, 70).to(dtype)
    torch.manual_seed(5)
    y = Dropout(0.3)(x)
    y.backward(upstream)
    torch.manual_seed(5)
    keep, scale = keep_mask(x, 0.3)  # the same draw
    for got, value in ((y, x.detach()), (x.grad, upstream)):
        assert got.dtype == dtype and torch.equal(got, (value.float() * keep * scale).to(dtype))


def test_random_words_are_uniform_in_every_bit_and_follow_the_global_seed() -> None:
    torch.manual_seed(4)
    words = random_words(20_000, torch.device("cpu"))
    assert words.shape == (20_000,) and words.dtype == torch.int64
    bits = (words[:, None] >> torch.arange(64)) & 1  # bit 63 through the arithmetic shift's sign: still 0/1
    assert torch.allclose(bits.float().mean(0), torch.full((64,), 0.5), atol=0.015)
    torch.manual_seed(4)
    assert torch.equal(words, random_words(20_000, torch.device("cpu")))
