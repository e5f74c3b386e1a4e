"""DenseGATConv and MeanSAGEConv vs PyG's GATConv and SAGEConv: outputs, every gradient, state dicts."""
from __future__ import annotations

import pytest
import torch
from torch_geometric.nn import GATConv, SAGEConv

from cg.graph.adjacency import mean_adjacency
from cg.model.neighbours import DenseGATConv, MeanSAGEConv, dense_edges, mean_operators

N, IN, OUT = 40, 12, 8


def _graph(seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """A directed simple graph with self edges, uneven in-degrees and nodes 0-2 receiving no edge at all."""
    generator = torch.Generator().manual_seed(seed)
    pairs = torch.rand(N, N, generator=generator) < 0.3
    pairs |= torch.eye(N, dtype=torch.bool)
    pairs[:3] = False  # rows are targets
    target, source = pairs.nonzero().T
    order = torch.randperm(len(source), generator=generator)  # PyG takes edges in any order
    return torch.stack([source, target])[:, order], 0.5 + torch.rand(len(source), generator=generator)


def _moved(module: torch.nn.Module) -> None:
    with torch.no_grad():  # PyG starts the biases at zero: move every parameter so each path is tested
        for p in module.parameters():
            p.add_(0.3 * torch.randn_like(p))


def _same(ours: torch.Tensor, reference: torch.Tensor, x: torch.Tensor, mine: torch.nn.Module,
          theirs: torch.nn.Module, tolerance: float) -> None:
    """Equal outputs and gradients (for ``x`` and every parameter, by name) within ``tolerance`` of each
    one's largest value: the sums run in other orders, and some gradients cancel to ~1e-3 of their terms."""
    upstream = torch.randn_like(reference)
    names = ["x", *(name for name, _ in theirs.named_parameters())]
    grads = torch.autograd.grad((ours * upstream).sum(), [x, *mine.parameters()])
    expected = torch.autograd.grad((reference * upstream).sum(), [x, *theirs.parameters()])
    for name, a, b in zip(["output", *names], [ours, *grads], [reference, *expected], strict=True):
        assert b.abs().max() > 0, f"{name}: zero in the reference, so nothing is compared"
        assert (a - b).abs().max() <= tolerance * b.abs().max(), name


@pytest.mark.parametrize("heads", [1, 3])
@pytest.mark.parametrize("seed", [0, 1])
def test_dense_gat_is_pyg_gat(heads: int, seed: int) -> None:
    torch.manual_seed(seed)  # in float64: a wrong term moves the result far more than rounding does
    reference = GATConv(IN, OUT, heads=heads, concat=False, edge_dim=1, add_self_loops=False).double()
    _moved(reference)
    ours = DenseGATConv(IN, OUT, heads=heads).double()
    ours.load_state_dict(reference.state_dict())  # the same names and shapes, both ways
    reference.load_state_dict(ours.state_dict())
    edge_index, weight = _graph(seed)
    weight = weight.double()
    x = torch.randn(N, IN, dtype=torch.float64, requires_grad=True)
    out = ours(x, dense_edges(edge_index, weight, N))
    expected = reference(x, edge_index, edge_attr=weight[:, None])
    assert torch.equal(out[:3], ours.bias.expand(3, OUT))  # no incoming edge: the bias alone, as in PyG
    _same(out, expected, x, ours, reference, 1e-12)


def test_dense_gat_starts_as_pyg_gat() -> None:
    torch.manual_seed(0)
    ours = DenseGATConv(IN, OUT, heads=2)
    torch.manual_seed(0)
    reference = GATConv(IN, OUT, heads=2, concat=False, edge_dim=1, add_self_loops=False)
    for (name, a), b in zip(ours.state_dict().items(), reference.state_dict().values()):
        assert torch.equal(a, b), name  # same draws, same order: an untrained model is PyG's


def test_dense_edges_refuse_a_repeated_edge() -> None:
    edge_index, weight = _graph(0)
    repeated = torch.cat([edge_index, edge_index[:, :2]], dim=1)
    with pytest.raises(ValueError, match="2 edge"):
        dense_edges(repeated, torch.cat([weight, weight[:2]]), N)
    mask, dense = dense_edges(edge_index, weight, N)
    assert int(mask.sum()) == edge_index.shape[1]
    assert torch.equal(dense[edge_index[1], edge_index[0]], weight)  # row = target, column = source


@pytest.mark.parametrize("seed", [0, 1])
def test_mean_sage_is_pyg_sage(seed: int) -> None:
    torch.manual_seed(seed)
    reference = SAGEConv(IN, OUT)
    _moved(reference)
    ours = MeanSAGEConv(IN, OUT)
    ours.load_state_dict(reference.state_dict())
    edge_index, _ = _graph(seed)
    x = torch.randn(N, IN, requires_grad=True)
    mean, mean_t, mean_x = mean_operators(edge_index, x.detach())
    out = ours(x, mean, mean_t)
    _same(out, reference(x, edge_index), x, ours, reference, 1e-6)
    with torch.no_grad():  # the constant features' mean, given, is the same as taken
        assert torch.equal(ours(x, mean, mean_t, mean_x=mean_x), out)


def test_mean_adjacency_counts_repeats_and_ignores_weights() -> None:
    edge_index = torch.tensor([[1, 1, 2, 0], [0, 0, 0, 2]])  # 1 -> 0 twice, 2 -> 0, 0 -> 2; none into 1
    dense = mean_adjacency(edge_index, 3).to_dense()
    assert torch.allclose(dense, torch.tensor([[0.0, 2 / 3, 1 / 3], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]))
