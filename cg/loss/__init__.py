"""Contrastive losses; see :mod:`cg.loss.contrastive`."""
from __future__ import annotations

from types import MappingProxyType

from cg.loss.contrastive import (
    clipgraphs_loss,
    infonce_loss,
    margin_loss,
    npair_loss,
    similarities,
    triplet_loss,
)

# read-only name -> function table for code that picks a loss by name rather than by _target_
LOSSES = MappingProxyType(
    {
        "clipgraphs": clipgraphs_loss,
        "infonce": infonce_loss,
        "triplet": triplet_loss,
        "margin": margin_loss,
        "npair": npair_loss,
    }
)

__all__ = [
    "LOSSES",
    "clipgraphs_loss",
    "infonce_loss",
    "margin_loss",
    "npair_loss",
    "similarities",
    "triplet_loss",
]
