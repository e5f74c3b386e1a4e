"""One trained graph model: the training graph of some nodes, the network, its sampler and optimizer."""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import torch
from hydra.utils import get_class, instantiate
from omegaconf import DictConfig

from cg import data
from cg.errors import ConfigError
from cg.graph.build import KnowledgeGraph, annotation_scores, build_graph, clique_order
from cg.model.checkpoint import load_released
from cg.train.inference import affinities
from cg.train.loop import adam, fit, loss_function, sampler_for

if TYPE_CHECKING:
    from cg.train.pipeline import Setup


def make_graph(cfg: DictConfig, s: Setup, generator: torch.Generator, nodes: torch.Tensor | None = None) -> KnowledgeGraph:
    """The training graph of ``nodes`` (default: the split's train nodes). Annotation soft scores are read
    for the graph's objects only; the other objects' rows stay 0 and no edge reads them."""
    nodes = s.split.train if nodes is None else nodes
    nodes = nodes[clique_order(s.object_room[s.features.node_object[nodes]])]
    objects = torch.unique(s.features.node_object[nodes])
    pos, neg = (np.zeros((len(s.features.objects), len(s.features.room_names))) for _ in range(2))
    pos[objects], neg[objects] = annotation_scores([s.features.objects[i] for i in objects.tolist()],
                                                   cfg.edges.min_agreement)
    # a network that does not say it reads only the adjacency gets the whole edge list
    edge_list = getattr(get_class(cfg.model.net._target_), "needs_edge_list", True)
    return build_graph(s.features.x[nodes], s.features.node_object[nodes], s.object_room, s.features.rooms,
                       pos, neg, cfg.edges, generator, edge_list)


def nodes_of(s: Setup, objects: torch.Tensor) -> torch.Tensor:
    """Node ids ``(n,)`` of the given object indices (all of each object's nodes)."""
    return torch.nonzero(torch.isin(s.features.node_object, objects)).flatten()


def make_model(cfg: DictConfig):
    model = instantiate(cfg.model.net)
    if cfg.model.init == "released":
        if cfg.arch.name != "vit":
            raise ConfigError(f"model.init=released with arch={cfg.arch.name}: expected arch=vit (the released "
                              "network was trained on ViT-H/14 features)")
        try:
            load_released(model, data.released_checkpoint())
        except ValueError as error:
            raise ConfigError(f"model.init=released with model.net {cfg.model.net._target_}: {error}") from None
    return model


@dataclass
class Trainer:
    """A model, its sampler and optimizer over one training graph; ``scores`` queries it as in the paper."""

    cfg: DictConfig
    s: Setup
    graph: KnowledgeGraph

    def __post_init__(self) -> None:
        self.model = make_model(self.cfg)
        self.sampler = sampler_for(self.cfg.sampling, self.graph)
        self.optimizer = adam(self.model, self.cfg.train)
        self.loss = loss_function(self.cfg.loss)

    def scores(self, nodes: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Objects ``(o,)`` and their room scores ``(o, R)`` for the queries of ``nodes``."""
        return self._scores(self.s.query_graph(nodes, self.cfg.inference.query))

    def _scores(self, queries) -> tuple[torch.Tensor, torch.Tensor]:
        return affinities(self.model, self.graph, *queries, self.cfg.inference.rooms)

    def fit(self, val_nodes: torch.Tensor, train_cfg, log, generator):
        """Train, validating on ``val_nodes`` (their query graph built once); the model ends at its best
        validation epoch."""
        val = self.s.query_graph(val_nodes, self.cfg.inference.query)
        return fit(self.model, self.graph, self.sampler, self.loss, self.optimizer, train_cfg,
                   lambda m: self.s.mean_ap(*self._scores(val)), log, generator)
