"""Contrastive losses; see :mod:`cg.loss.contrastive`."""
from __future__ import annotations

from cg.loss.contrastive import (
    clipgraphs_loss,
    infonce_loss,
    margin_loss,
    npair_loss,
    similarities,
    triplet_loss,
)


__all__ = [
    "clipgraphs_loss",
    "infonce_loss",
    "margin_loss",
    "npair_loss",
    "similarities",
    "triplet_loss",
]
