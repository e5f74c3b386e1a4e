"""Samplers of (anchor, positive, K negatives) node ids; see :mod:`cg.sampling.samplers`."""
from __future__ import annotations

from cg.sampling.base import Batch, Sampler, distinct_below, random_subset
from cg.sampling.samplers import HardNegativeSampler, ObjectAnchorSampler, RoomAnchorSampler


__all__ = [
    "Batch",
    "HardNegativeSampler",
    "ObjectAnchorSampler",
    "RoomAnchorSampler",
    "Sampler",
    "distinct_below",
    "random_subset",
]
