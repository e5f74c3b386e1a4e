"""Multimodal node features: per-image CLIP features and room/object text features in one store.

Store API: :class:`ImageFeatures`, :func:`read_store`, :func:`write_store`, :func:`synth_store`.
Extraction and import live in :mod:`cg.features.extract` and :mod:`cg.features.released` (they load
open_clip/Hydra, so they are not imported here); the CLI is ``python -m cg.features``.
"""
from cg.features.errors import FeatureError
from cg.features.store import ImageFeatures, read_store, write_store
from cg.features.synth import synth_store, synth_tree

__all__ = ["FeatureError", "ImageFeatures", "read_store", "synth_store", "synth_tree", "write_store"]
