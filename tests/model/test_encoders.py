"""Every ``model=`` encoder: ``rows`` returns those rows of the full output, with the same gradients."""
from __future__ import annotations

import pytest
import torch
from hydra.utils import instantiate
from torch_geometric.nn import GATConv, SAGEConv

from cg.graph.build import build_graph, isolated
from tests.conftest import CONF, compose_config

MODELS = sorted(p.stem for p in (CONF / "model").glob("*.yaml"))


def _graph(cfg, dim: int):
    """Three rooms of 80 image nodes: their cliques are dense blocks, as at paper scale."""
    generator = torch.Generator().manual_seed(0)
    node_object = torch.arange(6).repeat_interleave(40)
    object_room = torch.tensor([0, 0, 1, 1, 2, 2])
    x, rooms = torch.randn(len(node_object), dim, generator=generator), torch.randn(3, dim, generator=generator)
    pos, neg = torch.rand(2, 6, 3, generator=generator).numpy()
    return build_graph(x, node_object, object_room, rooms, pos, neg, cfg.edges, generator)


@pytest.mark.parametrize("model", MODELS)
def test_rows_are_the_rows_of_the_full_output(model: str, tmp_path) -> None:
    cfg = compose_config([f"model={model}"], tmp_path)
    torch.manual_seed(0)
    net = instantiate(cfg.model.net).eval()  # in_dim = out_dim = the arch's width, for the residual model
    with torch.no_grad():
        for p in net.parameters():  # residual heads and the propagation mix start at zero: move them
            p.add_(0.1 * torch.randn_like(p))
    data = _graph(cfg, cfg.arch.dim).data
    assert len(data.adj.blocks) == 3
    rows = torch.tensor([200, 3, 4, 90, 241, 4, 150])  # any order, a repeat, rooms (240-242) included
    upstream = torch.randn(len(rows), net(data).shape[1])
    grads = []
    for out in (lambda: net(data, rows=rows), lambda: net(data)[rows]):
        net.zero_grad()
        (out() * upstream).sum().backward()
        grads.append([p.grad.clone() for p in net.parameters()])
    with torch.no_grad():
        assert torch.allclose(net(data, rows=rows), net(data)[rows], atol=1e-6)
    for restricted, full in zip(*grads):  # equal up to float32 rounding of differently ordered sums
        assert (restricted - full).abs().max() <= 1e-5 * full.abs().max().clamp(min=1)


def test_room_nodes_start_at_clip_and_move_only_the_rooms(tmp_path) -> None:
    cfg = compose_config(["model=room_nodes", "arch=convnext"], tmp_path)
    net = instantiate(cfg.model.net)
    graph = _graph(cfg, cfg.arch.dim)
    data, rooms = graph.data, graph.room_nodes
    unit = torch.nn.functional.normalize(data.x, dim=1)
    assert torch.allclose(net(data), unit)  # untrained: every node is its CLIP direction (zero-shot)
    with torch.no_grad():
        net.offset[1] = 1.0
    moved = net(data)
    assert torch.allclose(moved[rooms[1]], unit[rooms[1]] + 1.0)
    untouched = torch.ones(len(unit), dtype=torch.bool)
    untouched[rooms[1]] = False
    assert torch.allclose(moved[untouched], unit[untouched])  # objects and the other rooms stay
    queries = isolated(data.x[:5])  # queries alone carry no room slot: no offset, whatever their index
    assert torch.allclose(net(queries), unit[:5])


class _PyGMessages:
    """The same encoder with PyG's own per-edge layers (its conv classes' ``forward``) on the edge list."""

    def propagate(self, conv, x, data, rows=None):
        if isinstance(conv, GATConv):
            out = GATConv.forward(conv, x, data.edge_index, edge_attr=data.edge_weight[:, None])
        else:
            out = SAGEConv.forward(conv, x, data.edge_index)
        return out if rows is None else out[rows]


@pytest.mark.parametrize("model,derived", [("gat", "gat_edges"), ("sage", "sage_mean")])
def test_gat_and_sage_are_pygs_and_build_what_they_derive_from_a_graph_once(model, derived, tmp_path) -> None:
    cfg = compose_config([f"model={model}"], tmp_path)
    torch.manual_seed(0)
    net = instantiate(cfg.model.net).eval()
    reference = type("Reference", (_PyGMessages, type(net)), {})(**{k: v for k, v in cfg.model.net.items()
                                                                   if k != "_target_"}).eval()
    reference.load_state_dict(net.state_dict())
    data = _graph(cfg, cfg.arch.dim).data
    assert derived not in data  # the graph builder knows nothing of one encoder's needs
    with torch.no_grad():
        ours, expected = net(data), reference(data)
        kept = data[derived]
        assert torch.equal(net(data), ours) and data[derived] is kept  # the second forward reused it
    assert (ours - expected).abs().max() <= 1e-5 * expected.abs().max()  # every layer, not only the first
