"""The three samplers: room anchor (the paper's), object anchor, hard negatives.

All are vectorised over the batch and over K; randomness comes only from the
``torch.Generator`` passed to ``sample``, so a seed fixes the batch.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor

from cg.errors import ConfigError
from cg.sampling.base import Batch, Sampler, distinct_below, random_subset


class RoomAnchorSampler(Sampler):
    """Paper sampling: anchor = a room, positive = a training node in it, K negatives outside it.

    The anchor room is uniform over rooms with at least one training node; the
    positive is uniform among that room's training nodes; the K negatives are
    distinct training nodes of other rooms, uniform without replacement.
    Raises ValueError at construction if some eligible room has fewer than K
    training nodes outside it.
    """

    def __init__(self, *args, **kwargs) -> None:
        """Arguments as :class:`Sampler`."""
        super().__init__(*args, **kwargs)
        self._counts = torch.bincount(self.train_node_room, minlength=self.n_rooms)
        # training indices grouped by room; room r owns _by_room[_offsets[r] : _offsets[r] + _counts[r]]
        self._by_room = torch.argsort(self.train_node_room, stable=True)
        self._offsets = torch.cumsum(self._counts, 0) - self._counts
        self._eligible = torch.nonzero(self._counts > 0).flatten()
        outside = len(self.train_nodes) - self._counts[self._eligible]
        if (outside < self.k).any():
            fewest = int(outside.argmin())
            raise ConfigError(f"sampling.k={self.k}: expected at most {int(outside[fewest])}, the training nodes "
                              f"outside room {int(self._eligible[fewest])} (the fewest of any anchor room)")

    def _anchor_and_positive(self, generator: torch.Generator) -> tuple[Tensor, Tensor]:
        """Anchor rooms ``(B,)`` (room index) and positives ``(B,)`` (training index)."""
        pick = torch.randint(len(self._eligible), (self.batch_size,), generator=generator)
        room = self._eligible[pick]
        # float64 so that u * count never rounds up to count
        u = torch.rand(self.batch_size, generator=generator, dtype=torch.float64)
        within = (u * self._counts[room]).long()
        return room, self._by_room[self._offsets[room] + within]

    def _negatives(self, room: Tensor, generator: torch.Generator, embeddings: Tensor | None) -> Tensor:
        """``(B, K)`` distinct training indices outside each anchor room, uniformly; ``embeddings`` is for
        subclasses."""
        # the outside of room r is _by_room without r's run: number it 0..n - count - 1 and skip the run
        start, count = self._offsets[room, None], self._counts[room, None]
        pick = distinct_below(len(self.train_nodes) - count[:, 0], self.k, generator)
        return self._by_room[torch.where(pick < start, pick, pick + count)]

    def sample(self, generator: torch.Generator, embeddings: Tensor | None = None) -> Batch:
        """Draw ``batch_size`` samples; ``embeddings`` is unused here."""
        room, positive = self._anchor_and_positive(generator)
        negatives = self._negatives(room, generator, embeddings)
        return Batch(
            anchor=self.room_nodes[room],
            positive=self.train_nodes[positive],
            negatives=self.train_nodes[negatives],
            pos_weight=self.pos_weight_of[positive],
        )


class HardNegativeSampler(RoomAnchorSampler):
    """Room-anchor sampling whose K negatives are the hardest of a random pool.

    A pool of ``pool`` distinct outside-room training nodes is drawn uniformly
    (all of them if a room has fewer outside), then the K with the highest
    cosine similarity to the anchor room's current embedding are kept. The
    selection runs without grad. ``sample`` needs ``embeddings (n_nodes, D)``.
    """

    needs_embeddings = True

    def __init__(self, *args, pool: int, **kwargs) -> None:
        """Arguments as :class:`Sampler`, plus the candidate ``pool`` size."""
        super().__init__(*args, **kwargs)
        if pool < self.k:
            raise ConfigError(f"sampling.pool={pool}: expected >= sampling.k={self.k}")
        self.pool = pool

    @torch.no_grad()
    def _negatives(self, room: Tensor, generator: torch.Generator, embeddings: Tensor | None) -> Tensor:
        if embeddings is None or embeddings.dim() != 2:
            raise ValueError("HardNegativeSampler.sample needs embeddings (n_nodes, D)")
        outside = self.train_node_room[None, :] != room[:, None]
        candidates = random_subset(outside, min(self.pool, len(self.train_nodes)), generator)
        anchor = F.normalize(embeddings[self.room_nodes[room].to(embeddings.device)], dim=-1)
        cand = F.normalize(embeddings[self.train_nodes[candidates].to(embeddings.device)], dim=-1)
        sim = torch.einsum("bd,bpd->bp", anchor, cand).cpu()
        # a pool larger than a room's outside set pads with inside nodes; never pick them
        sim = sim.masked_fill(~outside.gather(1, candidates), float("-inf"))
        return candidates.gather(1, sim.topk(self.k, dim=1).indices)


class ObjectAnchorSampler(Sampler):
    """Anchor = a training node (uniform), positive = its GT room node, K distinct other room nodes.

    Raises ValueError at construction unless ``k <= R - 1``.
    """

    def __init__(self, *args, **kwargs) -> None:
        """Arguments as :class:`Sampler`."""
        super().__init__(*args, **kwargs)
        if self.k > self.n_rooms - 1:
            raise ConfigError(f"sampling.k={self.k}: expected at most {self.n_rooms - 1} negative rooms (the rooms other "
                              "than an object's own)")

    def sample(self, generator: torch.Generator, embeddings: Tensor | None = None) -> Batch:
        """Draw ``batch_size`` samples; ``embeddings`` is unused here."""
        anchor = torch.randint(len(self.train_nodes), (self.batch_size,), generator=generator)
        room = self.train_node_room[anchor]
        other = torch.arange(self.n_rooms)[None, :] != room[:, None]
        negatives = random_subset(other, self.k, generator)
        return Batch(
            anchor=self.train_nodes[anchor],
            positive=self.room_nodes[room],
            negatives=self.room_nodes[negatives],
            pos_weight=self.pos_weight_of[anchor],
        )
