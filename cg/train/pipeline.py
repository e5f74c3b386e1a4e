"""``method=clipgraphs`` and ``method=zero_shot``: features -> protocol -> graph -> training -> evaluation."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from hydra.utils import get_class, instantiate
from omegaconf import DictConfig
from torch_geometric.data import Data

from cg import data
from cg.evaluate import metrics
from cg.evaluate.results import Evaluation, evaluate
from cg.evaluate.scores import cosine_scores
from cg.features.sources import NodeFeatures
from cg.graph.build import KnowledgeGraph, annotation_scores, build_graph, clique_order, isolated
from cg.graph.soft_scores import agreement_with, best_room
from cg.model.checkpoint import load_released
from cg.train.artifacts import log_training_artifacts
from cg.train.inference import affinities, object_scores
from cg.train.loop import adam, fit, loss_function, sampler_for
from cg.train.protocol import Split


@dataclass
class Setup:
    """What every method needs: node features, the split, and the truth of ``features.objects``."""

    features: NodeFeatures
    split: Split
    object_room: torch.Tensor  # (O,) true room index of each object
    truth: np.ndarray  # (O, R) bool

    def queries(self, nodes: torch.Tensor, mode: str) -> tuple[torch.Tensor, torch.Tensor]:
        """Query features and their objects: the nodes themselves, or their objects' text embeddings."""
        node_object = self.features.node_object[nodes]
        if mode == "nodes":
            return self.features.x[nodes], node_object
        if mode == "text":
            objects = torch.unique(node_object)
            return self.features.object_text[objects], objects
        raise ValueError(f"inference.query={mode!r}: expected 'nodes' or 'text'")

    def query_graph(self, nodes: torch.Tensor, mode: str) -> tuple[Data, torch.Tensor]:
        """:meth:`queries` as the graph they pass through the network in, ``isolated(x)``, and their objects."""
        x, node_object = self.queries(nodes, mode)
        return isolated(x.float()), node_object

    def mean_ap(self, objects: torch.Tensor, scores: torch.Tensor) -> float:
        """:meth:`evaluate`'s mAP alone, without its tables: what early stopping reads at every validation."""
        return metrics.mean_average_precision(scores.numpy(), self.truth[objects.numpy()])

    def evaluate(self, objects: torch.Tensor, scores: torch.Tensor, ties: str) -> Evaluation:
        rows = objects.numpy()
        names = [self.features.objects[i] for i in rows]
        return evaluate(scores.numpy(), self.truth[rows], names, self.features.room_names, ties)


def setup(cfg: DictConfig) -> Setup:
    features = instantiate(cfg.features.source)(cfg)
    split = instantiate(cfg.protocol.split)(features)
    truth_of, rooms = data.ground_truth(), data.rooms()
    object_room = torch.tensor([rooms.index(truth_of[o]) for o in features.objects])
    truth = np.eye(len(rooms), dtype=bool)[object_room.numpy()]
    return Setup(features, split, object_room, truth)


def run_zero_shot(cfg: DictConfig, tracker) -> Evaluation:
    """Untuned similarity of the test queries to the room features (no training)."""
    s = setup(cfg)
    tracker.set_tags(s.features.tags)
    tracker.log_metrics({f"split_{k}": v for k, v in s.split.sizes().items()})
    x, node_object = s.queries(s.split.test, cfg.inference.query)
    objects, scores = object_scores(cosine_scores(x, s.features.rooms), node_object)
    return s.evaluate(objects, scores, cfg.evaluate.ties)


def make_graph(cfg: DictConfig, s: Setup, generator: torch.Generator) -> KnowledgeGraph:
    pos, neg = annotation_scores(s.features.objects, cfg.edges.min_agreement)
    train = s.split.train[clique_order(s.object_room[s.features.node_object[s.split.train]])]
    # a network that does not say it reads only the adjacency gets the whole edge list
    edge_list = getattr(get_class(cfg.model.net._target_), "needs_edge_list", True)
    return build_graph(s.features.x[train], s.features.node_object[train], s.object_room, s.features.rooms,
                       pos, neg, cfg.edges, generator, edge_list)


def annotation_agreement(objects: list[str], object_room: torch.Tensor) -> dict[str, float]:
    """How often the annotation-derived best room equals the released ground truth."""
    notes, rooms = data.housekeep_annotations(), data.rooms()
    recep_room = np.array([rooms.index(room) for room, _ in notes.receptacles])
    best = best_room(notes.ranks, recep_room, len(rooms))[[notes.objects.index(o) for o in objects]]
    return {f"annotation_gt_{k}": float(v) for k, v in agreement_with(best, object_room.numpy()).items()}


def make_model(cfg: DictConfig):
    model = instantiate(cfg.model.net)
    if cfg.model.init == "released":
        load_released(model, data.released_checkpoint())
    elif cfg.model.init is not None:
        raise ValueError(f"model.init={cfg.model.init!r}: expected null or 'released'")
    return model


def run_clipgraphs(cfg: DictConfig, tracker) -> Evaluation:
    """Train the graph network on the training graph, select on val mAP, evaluate the test queries."""
    torch.manual_seed(cfg.seed)
    torch.use_deterministic_algorithms(cfg.train.deterministic, warn_only=True)
    # deterministic mode also fills every new tensor with NaN, in case a kernel read memory it had not
    # written: none here does (results are bit for bit the same without), and the fills were ~1 in 7 of a
    # short grid job's tensor ops
    torch.utils.deterministic.fill_uninitialized_memory = False
    generator = torch.Generator().manual_seed(cfg.seed)
    s = setup(cfg)
    tracker.set_tags(s.features.tags)
    graph = make_graph(cfg, s, generator)
    tracker.log_metrics({**graph.counts, **{f"split_{k}": v for k, v in s.split.sizes().items()},
                         **annotation_agreement(s.features.objects, s.object_room)})
    model = make_model(cfg)
    sampler = sampler_for(cfg.sampling, graph)
    optimizer = adam(model, cfg.train)

    val, test = (s.query_graph(nodes, cfg.inference.query) for nodes in (s.split.val, s.split.test))
    validate = lambda m: s.mean_ap(*affinities(m, graph, *val, cfg.inference.rooms))
    result = fit(model, graph, sampler, loss_function(cfg.loss), optimizer, cfg.train, validate,
                 tracker.log_metrics, generator)
    tracker.log_metrics({"best_epoch": result.best_epoch, "best_val_mAP": result.best_val, "epochs_run": result.epochs_run})
    objects, scores = affinities(model, graph, *test, cfg.inference.rooms)
    evaluation = s.evaluate(objects, scores, cfg.evaluate.ties)
    log_training_artifacts(tracker, cfg, model, graph, s, objects, scores)
    return evaluation
