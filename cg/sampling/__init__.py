"""Samplers of (anchor, positive, K negatives) node ids; see :mod:`cg.sampling.samplers`."""
from __future__ import annotations

from types import MappingProxyType

from cg.sampling.base import Batch, Sampler, random_subset
from cg.sampling.samplers import HardNegativeSampler, ObjectAnchorSampler, RoomAnchorSampler

# read-only name -> class table for code that picks a sampler by name rather than by _target_
SAMPLERS = MappingProxyType(
    {
        "room_anchor": RoomAnchorSampler,
        "object_anchor": ObjectAnchorSampler,
        "hard_negative": HardNegativeSampler,
    }
)

__all__ = [
    "SAMPLERS",
    "Batch",
    "HardNegativeSampler",
    "ObjectAnchorSampler",
    "RoomAnchorSampler",
    "Sampler",
    "random_subset",
]
