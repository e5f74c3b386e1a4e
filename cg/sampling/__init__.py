"""Samplers of (anchor, positive, K negatives) node ids; see :mod:`cg.sampling.samplers`."""
from __future__ import annotations

from cg.sampling.base import Batch, Sampler, random_subset
from cg.sampling.samplers import HardNegativeSampler, ObjectAnchorSampler, RoomAnchorSampler


__all__ = [
    "Batch",
    "HardNegativeSampler",
    "ObjectAnchorSampler",
    "RoomAnchorSampler",
    "Sampler",
    "random_subset",
]
