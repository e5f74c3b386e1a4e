"""A full tiny training run on a separable toy graph: the harness must learn it."""
import numpy as np
import pytest
import torch

from cg.evaluate.metrics import summarize
from cg.graph.build import build_graph, isolated
from cg.loss import clipgraphs_loss
from cg.model.encoders import GCNEncoder
from cg.sampling import RoomAnchorSampler
from cg.train.inference import affinities
from cg.train.loop import fit
from omegaconf import OmegaConf

from tests.conftest import compose_config


def toy(seed=0, n_rooms=4, per_room=12, dim=16):
    g = torch.Generator().manual_seed(seed)
    prototypes = torch.randn(n_rooms, dim, generator=g)
    object_room = torch.arange(n_rooms).repeat_interleave(per_room)
    x = prototypes[object_room] + 0.8 * torch.randn(len(object_room), dim, generator=g)
    rooms = torch.randn(n_rooms, dim, generator=g)  # room features unrelated to their objects
    return x, object_room, rooms


@pytest.mark.parametrize("precision", ["fp32", "bf16"])
def test_gcn_learns_a_separable_toy_graph(precision, tmp_path):
    torch.manual_seed(0)
    x, object_room, rooms = toy()
    n = len(object_room)
    fold = torch.arange(n) % 4
    train, val, test = torch.nonzero(fold >= 2).flatten(), torch.nonzero(fold == 1).flatten(), torch.nonzero(fold == 0).flatten()
    pos = np.full((n, 4), 0.5)
    neg = np.full((n, 4), 0.2)
    # rooms linked to nothing: before training their embeddings say nothing about their objects
    cfg = compose_config(["edges.spec.correct_room.enabled=false", "edges.spec.wrong_room.enabled=false"], tmp_path)
    generator = torch.Generator().manual_seed(0)
    graph = build_graph(x[train], train, object_room, rooms, pos, neg, cfg.edges, generator)
    model = GCNEncoder(16, [32, 16], 16, dropout=0.0, negative_slope=0.2)
    sampler = RoomAnchorSampler(graph.room_nodes, torch.arange(len(train)), graph.node_room, graph.pos_weight,
                                k=5, batch_size=32)
    loss = lambda *a: clipgraphs_loss(*a, temperature=0.1)
    def mean_ap(m, nodes):  # selection reads the val nodes only; the test nodes are scored once, at the end
        _, scores = affinities(m, graph, isolated(x[nodes]), torch.arange(len(nodes)), "graph")
        return summarize(scores.numpy(), np.eye(4, dtype=bool)[object_room[nodes].numpy()])["mAP"]

    before = mean_ap(model, test)
    train_cfg = OmegaConf.create({"epochs": 150, "eval_every": 10, "patience": 100, "progress": False,
                                  "precision": precision})
    result = fit(model, graph, sampler, loss, torch.optim.Adam(model.parameters(), lr=0.01), train_cfg,
                 lambda m: mean_ap(m, val), lambda values, step: None, generator)
    assert result.epochs_run == 150 and result.best_val > 0.85
    assert before < 0.7
    assert mean_ap(model, test) > 0.95
