"""Inference as in the paper: queries pass through the network alone (self edges only); rooms come from the graph."""
from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from cg.evaluate.scores import cosine_scores, mean_by_object
from cg.graph.build import KnowledgeGraph, isolated

if TYPE_CHECKING:
    from torch_geometric.data import Data


@torch.no_grad()
def embed_alone(model, x: torch.Tensor) -> torch.Tensor:
    """Embeddings ``(n, out)`` of nodes ``x (n, d)`` that see no other node."""
    return embed(model, isolated(x.float()))


@torch.no_grad()
def embed(model, queries: Data) -> torch.Tensor:
    """Embeddings ``(q, out)`` of the nodes of a query graph, ``isolated(x)`` (each node sees only itself)."""
    model.eval()
    return model(queries)


@torch.no_grad()
def room_embeddings(model, graph: KnowledgeGraph, mode: str) -> torch.Tensor:
    """Room embeddings ``(R, out)``: from the trained graph (``graph``) or passed alone (``alone``)."""
    model.eval()
    if mode == "graph":
        return model(graph.data)[graph.room_nodes]
    if mode == "alone":
        return embed_alone(model, graph.data.x[graph.room_nodes])
    raise ValueError(f"inference.rooms={mode!r}: expected 'graph' or 'alone'")


def object_scores(query_scores: torch.Tensor, query_object: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Average node scores ``(q, R)`` per object; returns (object indices ``(m,)``, scores ``(m, R)``)."""
    objects, local = torch.unique(query_object, return_inverse=True)
    return objects, mean_by_object(query_scores, local, len(objects))


def affinities(model, graph: KnowledgeGraph, queries: Data, node_object: torch.Tensor, rooms: str):
    """Object-room affinities for the nodes of the query graph ``queries`` (``isolated(x)`` of features
    ``x (q, d)``: build it once for queries asked at every validation) of objects ``node_object (q,)``."""
    scores = cosine_scores(embed(model, queries), room_embeddings(model, graph, rooms))
    return object_scores(scores, node_object)
