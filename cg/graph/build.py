"""The knowledge graph as a PyG ``Data``: object nodes, then room nodes, edges from ``conf/edges``."""
from __future__ import annotations

import copy
import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from cg import data
from cg.graph.adjacency import gcn_normalized_parts
from cg.graph.blocks import MIN_BLOCK, BlockAdjacency
from cg.graph.cliques import Clique
from cg.graph.edges import EdgeTable, build_edges_and_cliques, resolve_negative_weights, self_edges_only, validate_weights
from cg.graph.soft_scores import soft_scores
from cg.graph.spec import EdgeSpec

if TYPE_CHECKING:
    from torch_geometric.data import Data


def edge_spec(cfg: DictConfig) -> EdgeSpec:
    """``cfg.spec`` checked against the ``EdgeSpec`` schema: a misspelt key or a wrong type fails here."""
    return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(EdgeSpec), cfg.spec))


def annotation_scores(objects: list[str], min_agreement: float | None) -> tuple[np.ndarray, np.ndarray]:
    """Positive and negative soft scores ``(len(objects), R)`` from Housekeep's annotations of ``objects``."""
    notes = data.housekeep_annotations()
    rooms = data.rooms()
    recep_room = np.array([rooms.index(room) for room, _ in notes.receptacles])
    columns = [notes.objects.index(o) for o in objects]  # only these objects' annotations are read
    return soft_scores(notes.ranks[:, columns, :], recep_room, len(rooms), min_agreement)


def to_data(x: torch.Tensor, table: EdgeTable, add_self_loops: bool = False, groups: torch.Tensor | None = None,
            cliques: Sequence[Clique] = ()) -> Data:
    """A ``Data`` with the edge list and, computed once here, the GCN-normalised adjacency ``adj``,
    ``adj_x = adj @ x`` (a GCN's first propagation of the constant features) and ``adj_x_t``, its
    transpose laid out row-major (the first layer's weight gradient multiplies by it every step).

    ``adj`` is a :class:`BlockAdjacency`; ``groups (n,)``, a clique id per node (``-1``: none), makes the
    cliques dense blocks of it. ``cliques``: edges outside ``table``, each the whole of one group's
    same-room edges (so ``groups`` is needed with them); with any, the edge list is incomplete and ``Data``
    has none (no ``edge_index``, ``edge_weight``, ``edge_type``). What only one encoder derives from the
    edge list (GAT's dense edges, SAGE's mean) that encoder builds at its first use of the graph."""
    validate_weights(table)
    edge_index = torch.stack([table.src, table.dst])
    adj, dense = gcn_normalized_parts(edge_index, table.weight, x.shape[0], add_self_loops,
                                      [(c.members, c.weight) for c in cliques])
    adj = BlockAdjacency.from_csr(adj, groups, cliques={int(groups[c.members[0]]): d for c, d in zip(cliques, dense)})
    adj_x = adj @ x
    edges = {} if cliques else {"edge_index": edge_index, "edge_weight": table.weight, "edge_type": table.etype}
    from torch_geometric.data import Data  # PyG imports torch._dynamo (~2 s): only commands that build a graph pay it

    return Data(x=x, **edges, adj=adj, adj_x=adj_x, adj_x_t=adj_x.t().contiguous())


def clique_order(node_room: torch.Tensor) -> torch.Tensor:
    """``(n,)`` a stable order of the nodes by true room: built in it, a graph's same-room cliques are
    contiguous blocks of the adjacency, multiplied without gathering (see ``cg.graph.blocks``)."""
    return torch.argsort(node_room, stable=True)


def isolated(x: torch.Tensor) -> Data:
    """Nodes with self edges only: how queries pass through the network at inference."""
    return to_data(x, self_edges_only(x.shape[0]))


@dataclass
class KnowledgeGraph:
    """The training graph. Nodes ``0..n-1`` are object nodes, ``n..n+R-1`` rooms.

    node_object ``(n,)`` object index; node_room ``(n,)`` its true room; pos_weight ``(n,)`` the weight of
    its edge to that room (the loss's anchor-positive weight).
    """

    data: Data
    node_object: torch.Tensor
    node_room: torch.Tensor
    room_nodes: torch.Tensor
    pos_weight: torch.Tensor
    counts: dict[str, int]

    def to(self, device: torch.device | str) -> KnowledgeGraph:
        """The graph with what the network reads (``data``: features, adjacency, edge list) on ``device``. The
        node tables stay on the CPU, where the sampler draws from them with a CPU generator: a seed draws
        the same batches on every device (a training step moves each batch to ``data``'s device)."""
        data = copy.copy(self.data)  # shallow: this graph's own Data keeps its tensors where they are
        data.to(device, *[key for key in data.keys() if key != "adj"])
        data.adj = data.adj.to(device=device)  # not a tensor: Data.to would skip it without a word
        return dataclasses.replace(self, data=data)


def build_graph(
    x_objects: torch.Tensor, node_object: torch.Tensor, object_room: torch.Tensor, x_rooms: torch.Tensor,
    pos: np.ndarray, neg: np.ndarray, cfg: DictConfig, generator: torch.Generator, edge_list: bool = True,
) -> KnowledgeGraph:
    """Build the graph of ``x_objects (n, d)`` and ``x_rooms (R, d)`` with the edge options ``cfg`` (conf/edges).

    ``edge_list=False``: the same-room edges of rooms with at least ``MIN_BLOCK`` nodes go straight into
    the adjacency's dense blocks, never into an edge list (``Data`` then has none, see :func:`to_data`):
    what a network that reads only ``adj`` needs, and the only way a graph with ~10^8 same-room edges fits.
    """
    n, n_rooms = len(node_object), len(x_rooms)
    table, cliques = build_edges_and_cliques(node_object, object_room, n_rooms, torch.as_tensor(pos),
                                             torch.as_tensor(neg), edge_spec(cfg), generator,
                                             None if edge_list else MIN_BLOCK)
    table = resolve_negative_weights(table, cfg.negative_weights)
    groups = torch.cat([object_room[node_object], torch.full((n_rooms,), -1)])  # same-room cliques
    graph = to_data(torch.cat([x_objects, x_rooms]).float(), table, cfg.add_self_loops, groups, cliques)
    graph.room_slot = torch.cat([torch.full((n,), -1), torch.arange(n_rooms)])  # which room a node is (-1: an object)
    to_room = (table.etype == 4) & (table.src < n)
    pos_weight = torch.zeros(n)
    pos_weight[table.src[to_room]] = table.weight[to_room]
    counts = {f"edges_{name}": c for name, c in table.counts().items()}
    in_cliques = 2 * sum(c.pairs for c in cliques)  # each pair is an edge both ways
    counts["edges_same_room"] += in_cliques
    counts.update(nodes_objects=n, nodes_rooms=n_rooms, edges_total=len(table.src) + in_cliques)
    return KnowledgeGraph(graph, node_object, object_room[node_object], torch.arange(n, n + n_rooms), pos_weight, counts)
