"""Multimodal node features: per-image CLIP features and room/object text features in one store.

Store API: :class:`ImageFeatures`, :func:`read_store`, :func:`write_store`, :func:`synth_store`.
Extraction and import live in :mod:`cg.features.extract` and :mod:`cg.features.released` (they load
open_clip/Hydra, so they are not imported here); the CLI is ``python -m cg.features``. The names whose modules
need torch are imported from them when first read, so the CLI's parser answers without torch.
"""
from __future__ import annotations

from cg.exports import lazy_exports
from cg.features.errors import FeatureError

_HOMES = {  # name: the module of cg.features that defines it (they import torch)
    "ImageFeatures": "store", "read_store": "store", "write_store": "store",
    "synth_store": "synth", "synth_tree": "synth",
}

__all__ = sorted([*_HOMES, "FeatureError"])

__getattr__, __dir__ = lazy_exports(__name__, _HOMES)
