"""Inference as the paper has it (queries alone, rooms from the graph) and the t-SNE figure, on small real models."""
import numpy as np
import pytest
import torch

from cg.evaluate.tsne import tsne
from cg.features.sources import NodeFeatures
from cg.graph.build import build_graph, isolated
from cg.model.encoders import GCNEncoder
from cg.train.artifacts import graph_embeddings, tsne_figure
from cg.train.inference import affinities, embed_alone, object_scores, room_embeddings
from cg.train.pipeline import Setup
from tests.conftest import compose_config
from tests.train.test_learning import toy


@pytest.fixture(scope="module")
def setting(tmp_path_factory):
    x, object_room, rooms = toy(n_rooms=3, per_room=4, dim=8)
    n = len(object_room)
    cfg = compose_config([], tmp_path_factory.mktemp("inference"))
    graph = build_graph(x, torch.arange(n), object_room, rooms, np.full((n, 3), 0.5), np.full((n, 3), 0.2),
                        cfg.edges, torch.Generator().manual_seed(0))
    torch.manual_seed(0)
    return graph, GCNEncoder(8, [16], 8, dropout=0.5, negative_slope=0.2)


def test_room_embeddings_are_the_eval_outputs_of_the_room_nodes(setting):
    graph, model = setting
    model.eval()
    with torch.no_grad():
        expected = model(graph.data)[graph.room_nodes]
    for mode_before in (True, False):  # a model left in train mode (dropout on) still gives its eval output
        model.train(mode_before)
        torch.testing.assert_close(room_embeddings(model, graph, "graph"), expected, rtol=0, atol=0)
    model.train()
    alone = room_embeddings(model, graph, "alone")
    torch.testing.assert_close(alone, embed_alone(model, graph.data.x[graph.room_nodes]), rtol=0, atol=0)
    assert not torch.allclose(alone, expected)  # alone, a room sees none of its objects
    with pytest.raises(ValueError, match="inference.rooms='both'"):
        room_embeddings(model, graph, "both")


def test_a_query_is_embedded_alone_and_scored_per_object(setting):
    graph, model = setting
    model.train()
    queries = graph.data.x[:5]
    alone = embed_alone(model, queries)
    assert not model.training
    with torch.no_grad():  # one at a time gives the same rows: no query sees another
        one_by_one = torch.cat([model(isolated(q[None])) for q in queries])
    torch.testing.assert_close(alone, one_by_one, rtol=1e-6, atol=1e-6)
    objects, scores = affinities(model, graph, isolated(queries), torch.tensor([4, 2, 4, 2, 7]), "graph")
    rooms = room_embeddings(model, graph, "graph")
    cosine = torch.nn.functional.cosine_similarity(alone[:, None], rooms[None], dim=-1)
    assert objects.tolist() == [2, 4, 7]
    torch.testing.assert_close(scores, torch.stack([cosine[[1, 3]].mean(0), cosine[[0, 2]].mean(0), cosine[4]]))
    assert object_scores(cosine, torch.tensor([1, 1, 1, 1, 1]))[0].tolist() == [1]


def test_the_tsne_figure_shows_every_node_once_coloured_by_room(setting):
    graph, model = setting
    embeddings = graph_embeddings(model, graph)
    n, names = len(graph.node_object), ["bath", "hall", "kitchen"]
    rooms = torch.cat([graph.node_room, torch.arange(3)])
    figure = tsne_figure(embeddings, rooms, names, n)
    axes = figure.axes[0]
    expected = tsne(embeddings, perplexity=min(30.0, max(2.0, (n + 3 - 1) / 3))).numpy()
    objects, stars = axes.collections[0::2], axes.collections[1::2]
    for r in range(3):  # room r: its object nodes (small dots), then its room node (a large star)
        np.testing.assert_array_equal(objects[r].get_offsets(), expected[:n][graph.node_room.numpy() == r])
        np.testing.assert_array_equal(stars[r].get_offsets(), expected[n + r:n + r + 1])
        assert objects[r].get_sizes().tolist() == [8] and stars[r].get_sizes().tolist() == [160]
    assert [t.get_text() for t in axes.get_legend().get_texts()] == names
    assert tuple(figure.get_size_inches()) == (8, 7) and axes.get_position().x0 < 0.125  # laid out tight


def test_queries_are_the_nodes_or_their_objects_text_rows():
    node_object = torch.tensor([2, 0, 2, 1, 0, 2])  # image nodes of three objects, not in object order
    x, text = torch.arange(12.0).reshape(6, 2), torch.tensor([[0.0, 1.0], [1.0, 0.0], [2.0, 2.0]])
    features = NodeFeatures(x, node_object, [None] * 6, torch.zeros(2, 2), text, ["cup", "fork", "iron"],
                            ["bath", "hall"], "test")
    s = Setup(features, None, torch.tensor([0, 1, 0]), np.eye(2, dtype=bool)[[0, 1, 0]])
    nodes = torch.tensor([0, 2, 3])
    rows, objects = s.queries(nodes, "nodes")
    assert torch.equal(rows, x[[0, 2, 3]]) and objects.tolist() == [2, 2, 1]
    rows, objects = s.queries(nodes, "text")  # one query per object the nodes belong to, its text embedding
    assert objects.tolist() == [1, 2] and torch.equal(rows, text[[1, 2]])
    with pytest.raises(ValueError, match="inference.query='image'"):
        s.queries(nodes, "image")
