"""``method=clipgraphs`` and ``method=zero_shot``: features -> protocol -> graph -> training -> evaluation.

A method is a ``prepare`` function: it loads and builds everything from the config (so a value that cannot
work fails before an MLflow run exists) and returns the job that runs inside the run.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig

from cg import data
from cg.evaluate import metrics
from cg.evaluate.results import Evaluation, evaluate
from cg.evaluate.scores import cosine_scores
from cg.features.sources import NodeFeatures
from cg.graph.build import isolated
from cg.graph.soft_scores import agreement_with, best_room
from cg.tracking.mlflow_run import Tracker
from cg.train.artifacts import log_training_artifacts
from cg.train.checks import check_network
from cg.train.graph_cv import cross_validated
from cg.train.inference import object_scores
from cg.train.loop import check_sampler
from cg.train.protocol import Split
from cg.train.trainer import Trainer, make_graph, nodes_of

if TYPE_CHECKING:
    from torch_geometric.data import Data

Job = Callable[[Tracker], Evaluation]  # what a method's prepare step returns: the work done inside the run


@dataclass
class Setup:
    """What every method needs: node features, the split, and the truth of ``features.objects``."""

    features: NodeFeatures
    split: Split
    object_room: torch.Tensor  # (O,) true room index of each object
    truth: np.ndarray  # (O, R) bool

    def tags(self) -> dict[str, str | int]:
        """The features' tags, the split's node counts and each part's rooms (``cg.split.rooms.<part>``:
        ``room:count,...`` over the rooms in order, the part's distinct objects counted by ``object_room``,
        which for a graph run is taken before :func:`relabelled`): constants of the config and the data, so
        tags, not metrics."""
        tags: dict[str, str | int] = {**self.features.tags,
                                      **{f"cg.split.{name}": n for name, n in self.split.sizes().items()}}
        for name in ("train", "val", "test"):
            objects = torch.unique(self.features.node_object[getattr(self.split, name)])
            counts = torch.bincount(self.object_room[objects], minlength=len(self.features.room_names)).tolist()
            tags[f"cg.split.rooms.{name}"] = ",".join(f"{r}:{n}" for r, n in zip(self.features.room_names, counts))
        return tags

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
    """Features (checked against ``arch.dim``), the split and the truth: every method's inputs."""
    features = instantiate(cfg.features.source)(cfg).checked(cfg.arch.dim)
    split = instantiate(cfg.protocol.split)(features)
    truth_of, rooms = data.ground_truth(), data.rooms()
    object_room = torch.tensor([rooms.index(truth_of[o]) for o in features.objects])
    truth = np.eye(len(rooms), dtype=bool)[object_room.numpy()]
    return Setup(features, split, object_room, truth)


def prepare_zero_shot(cfg: DictConfig) -> Job:
    """Untuned similarity of the test queries to the room features (no training)."""
    s = setup(cfg)

    def job(tracker) -> Evaluation:
        tracker.set_tags(s.tags())
        x, node_object = s.queries(s.split.test, cfg.inference.query)
        objects, scores = object_scores(cosine_scores(x, s.features.rooms), node_object)
        return s.evaluate(objects, scores, cfg.evaluate.ties)

    return job


def relabelled(s: Setup, known: torch.Tensor, source) -> Setup:
    """``s`` with the rooms of the ``known`` objects taken from the label source ``source`` (conf/labels);
    every other object, the test objects among them, keeps its released room (what it is scored on).
    Soft labels count by their best room (``cg.train.checks`` refuses them for graphs before a run)."""
    names = [s.features.objects[i] for i in known.tolist()]
    object_room = s.object_room.clone()
    object_room[known] = source(names, s.object_room[known], len(s.features.room_names)).argmax(dim=1)
    return Setup(s.features, s.split, object_room, np.eye(s.truth.shape[1], dtype=bool)[object_room.numpy()])


def annotation_agreement(objects: list[str], object_room: torch.Tensor) -> dict[str, float]:
    """How often the annotation-derived best room equals the released ground truth."""
    notes, rooms = data.housekeep_annotations(), data.rooms()
    recep_room = np.array([rooms.index(room) for room, _ in notes.receptacles])
    best = best_room(notes.ranks, recep_room, len(rooms))[[notes.objects.index(o) for o in objects]]
    return {f"cg.annotation_gt.{k}": round(float(v), 6) for k, v in agreement_with(best, object_room.numpy()).items()}


def prepare_clipgraphs(cfg: DictConfig) -> Job:
    """Build what a CLIPGraphs run needs, so a value that cannot work fails before the run exists; the job
    trains on the training graph, chooses its epoch by ``selection=`` (val: early stopping on val mAP; cv: k
    folds over the train and val objects, then a refit) and evaluates the test queries."""
    torch.manual_seed(cfg.seed)
    torch.use_deterministic_algorithms(cfg.train.deterministic, warn_only=True)
    # deterministic mode also fills every new tensor with NaN, in case a kernel read memory it had not
    # written: none here does (results are bit for bit the same without), and the fills were ~1 in 7 of a
    # short grid job's tensor ops
    torch.utils.deterministic.fill_uninitialized_memory = False
    generator = torch.Generator().manual_seed(cfg.seed)
    s = setup(cfg)
    check_network(cfg, len(s.features.room_names))
    tags = {**s.tags(), **annotation_agreement(s.features.objects, s.object_room)}
    plan = instantiate(cfg.selection)(s.split, s.features.node_object, s.features.objects)
    s = relabelled(s, plan.known, instantiate(cfg.labels))
    if plan.cv:  # the fold graphs are built in the run, in order; their K is checked now, drawing nothing
        for fitted in [*(f for f, _ in plan.rounds), plan.final]:
            check_sampler(cfg.sampling, s.object_room[s.features.node_object[nodes_of(s, fitted)]],
                          len(s.features.room_names))
    trainer = None if plan.cv else Trainer(cfg, s, make_graph(cfg, s, generator, nodes_of(s, plan.final)))

    def job(tracker) -> Evaluation:
        tracker.set_tags(tags)  # taken before relabelled(): the released rooms, whatever labels= trains on
        trained = cross_validated(cfg, s, plan, tracker, generator) if plan.cv else trainer
        if not plan.cv:
            result = trained.fit(nodes_of(s, plan.rounds[0][1]), cfg.train, tracker.log_metrics, generator)
            tracker.log_metrics({"best_epoch": result.best_epoch, "best_val_mAP": result.best_val,
                                 "epochs_run": result.epochs_run})
        tracker.set_tags({f"cg.graph.{k}": v for k, v in trained.graph.counts.items()})
        objects, scores = trained.scores(s.split.test)
        evaluation = s.evaluate(objects, scores, cfg.evaluate.ties)
        log_training_artifacts(tracker, cfg, trained.model, trained.graph, s, objects, scores)
        return evaluation

    return job
