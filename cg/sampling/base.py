"""Shared pieces of the contrastive samplers: the batch record, the base class, subset sampling.

Samplers return node ids, i.e. row indices into the node embedding matrix.
Batch size: one call to ``sample`` draws ``batch_size`` independent
(anchor, positive, K negatives) samples; the paper's M (samples whose losses
are averaged per step) is this ``batch_size``.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import torch
from torch import Tensor


@dataclass
class Batch:
    """One step's samples: ``anchor, positive (B,)`` long, ``negatives (B, K)`` long, ``pos_weight (B,)`` float32."""

    anchor: Tensor
    positive: Tensor
    negatives: Tensor
    pos_weight: Tensor

    def gather(self, z: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """Rows of ``z (n_nodes, D)``: anchor ``(B, D)``, positive ``(B, D)``, negatives ``(B, K, D)``.

        One gather for all three: its backward scatters into one zero ``(n_nodes, D)`` gradient instead
        of three that are then summed; one split of its rows, whose backward concatenates the three
        gradients where slicing would pad each with zeros to the gather's size and add them up. The gather
        is ``index_select``, which copies and adds whole rows where ``z[ids]`` goes element by element
        (~5x faster both ways for 1024-d rows; the same sums in the same order, so the same bits).
        """
        b, k = self.negatives.shape
        anchor, positive, negatives = z.index_select(0, self._ids()).split([b, b, b * k])
        return anchor, positive, negatives.view(b, k, -1)

    def compact(self) -> tuple[Tensor, Batch]:
        """``(nodes, batch)``: the distinct node ids ``(S,)`` this batch reads, sorted, and the same batch
        with ids into ``nodes``, for a network that computes only those rows."""
        b, k = self.negatives.shape
        nodes, local = torch.unique(self._ids(), return_inverse=True)
        return nodes, Batch(local[:b], local[b:2 * b], local[2 * b:].view(b, k), self.pos_weight)

    def to(self, device: torch.device) -> Batch:
        """The same batch on ``device`` (no copies where its tensors are there already)."""
        return Batch(self.anchor.to(device), self.positive.to(device), self.negatives.to(device),
                     self.pos_weight.to(device))

    def _ids(self) -> Tensor:
        return torch.cat([self.anchor, self.positive, self.negatives.flatten()])


def random_subset(allowed: Tensor, k: int, generator: torch.Generator) -> Tensor:
    """Per row, ``k`` distinct allowed columns, uniformly at random without replacement.

    Args: allowed ``(B, N)`` bool; the caller guarantees ``k <= N`` (rows with
    fewer than k allowed columns get disallowed ones in their tail).
    Returns: ``(B, k)`` long column indices.
    """
    # the top-k of i.i.d. uniform keys is a uniform k-subset; disallowed keys sit below every allowed one
    keys = torch.rand(allowed.shape, generator=generator).masked_fill(~allowed, -1.0)
    return keys.topk(k, dim=1).indices


def distinct_below(bound: Tensor, k: int, generator: torch.Generator) -> Tensor:
    """Per row ``b``, ``k`` distinct integers of ``0..bound[b] - 1``, every k-subset equally likely.

    Robert Floyd's algorithm, vectorised over rows: ``k`` rounds of ``B`` draws, whatever the bound
    (a top-k of ``bound`` random keys per row costs ``B x bound`` draws). Order within a row is not
    uniform. Args: bound ``(B,)`` long, each ``>= k``. Returns: ``(B, k)`` long.
    """
    rows = len(bound)
    chosen = torch.empty(rows, k, dtype=torch.long)
    # float64 so that u * (j + 1) never rounds up to j + 1
    u = torch.rand(rows, k, generator=generator, dtype=torch.float64)
    for i in range(k):
        j = bound - k + i  # round i draws from 0..j; a repeat takes j itself, which no earlier round could
        t = (u[:, i] * (j + 1)).long()
        chosen[:, i] = torch.where((chosen[:, :i] == t[:, None]).any(1), j, t)
    return chosen


def _check_1d(name: str, t: Tensor, length: int | None = None) -> None:
    if t.dim() != 1 or (length is not None and len(t) != length):
        want = f"({length},)" if length is not None else "1-D"
        raise ValueError(f"{name} {tuple(t.shape)} must be {want}")


class Sampler(ABC):
    """Base of every sampler; holds and validates the training-node tables.

    ``needs_embeddings``: whether ``sample`` reads the current embeddings (then the network computes
    every node before sampling; otherwise sampling comes first and it computes the sampled rows).

    Args: room_nodes ``(R,)`` long node id of each room; train_nodes
    ``(n_train,)`` long node ids of the training object nodes; train_node_room
    ``(n_train,)`` long GT room (0..R-1) of each; pos_weight_of ``(n_train,)``
    float weight of the edge between each training node and its GT room;
    k negatives per sample; batch_size samples per call.
    """

    needs_embeddings = False

    def __init__(
        self,
        room_nodes: Tensor,
        train_nodes: Tensor,
        train_node_room: Tensor,
        pos_weight_of: Tensor,
        *,
        k: int,
        batch_size: int,
    ) -> None:
        self.room_nodes = torch.as_tensor(room_nodes, dtype=torch.long)
        self.train_nodes = torch.as_tensor(train_nodes, dtype=torch.long)
        self.train_node_room = torch.as_tensor(train_node_room, dtype=torch.long)
        self.pos_weight_of = torch.as_tensor(pos_weight_of, dtype=torch.float32)
        self.k = k
        self.batch_size = batch_size
        self._validate()

    @property
    def n_rooms(self) -> int:
        return len(self.room_nodes)

    def _validate(self) -> None:
        _check_1d("room_nodes", self.room_nodes)
        _check_1d("train_nodes", self.train_nodes)
        n_train = len(self.train_nodes)
        _check_1d("train_node_room", self.train_node_room, n_train)
        _check_1d("pos_weight_of", self.pos_weight_of, n_train)
        if n_train == 0 or self.n_rooms == 0:
            raise ValueError("need at least one room and one training node")
        if self.k < 1 or self.batch_size < 1:
            raise ValueError(f"k ({self.k}) and batch_size ({self.batch_size}) must be >= 1")
        if self.train_node_room.min() < 0 or self.train_node_room.max() >= self.n_rooms:
            raise ValueError(f"train_node_room values must lie in 0..{self.n_rooms - 1}")
        if len(torch.unique(self.train_nodes)) != n_train or len(torch.unique(self.room_nodes)) != self.n_rooms:
            raise ValueError("train_nodes and room_nodes must each be distinct")
        if torch.isin(self.train_nodes, self.room_nodes).any():
            raise ValueError("train_nodes and room_nodes overlap")

    @abstractmethod
    def sample(self, generator: torch.Generator, embeddings: Tensor | None = None) -> Batch:
        """Draw one batch; ``embeddings (n_nodes, D)`` is used only by samplers that need it."""
