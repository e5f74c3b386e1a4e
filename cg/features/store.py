"""The feature store: one safetensors file, image and text features plus their index.

Format ``cg.features/1``:

- tensors ``images`` (n, d), ``rooms`` (R, d), ``object_text`` (O, d), all float32;
- safetensors' header metadata (a str -> str map), each value JSON: ``format`` (the plain string
  ``cg.features/1``), ``image_objects``, ``image_ids``, ``image_hashes``, ``image_splits``,
  ``room_names``, ``object_names`` (lists, row order of the tensors) and ``meta`` (an object).

Safetensors is raw tensor bytes behind a JSON header, so reading a store never unpickles anything.
"""
from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import save as save_safetensors

from cg.data.loaders import repeated
from cg.features.errors import FeatureError
from cg.outputs import write_atomically

FORMAT = "cg.features/1"
SPLITS = ("train", "val", "test")
TENSOR_FIELDS = ("images", "rooms", "object_text")
LIST_FIELDS = ("image_objects", "image_ids", "image_hashes", "image_splits", "room_names", "object_names")
_SHA256 = re.compile(r"[0-9a-f]{64}")
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


@dataclass
class ImageFeatures:
    """Per-image CLIP features with the text features of the rooms and objects they are scored against.

    ``images`` (n, d) float32, row i shows object ``image_objects[i]``, was read from ``image_ids[i]``
    (path relative to the image folder) whose bytes hash to ``image_hashes[i]`` (sha256 hex), and
    belongs to split ``image_splits[i]`` (train/val/test or None). ``rooms`` (R, d) float32 in
    ``room_names`` order; ``object_text`` (O, d) float32 in ``object_names`` order. ``meta`` is
    JSON-serialisable provenance (model, pretrained tag or weights hash, dim, prompt templates, ...).
    """

    images: torch.Tensor
    image_objects: list[str]
    image_ids: list[str]
    image_hashes: list[str]
    image_splits: list[str | None]
    rooms: torch.Tensor
    room_names: list[str]
    object_text: torch.Tensor
    object_names: list[str]
    meta: dict[str, Any] = field(default_factory=dict)


def read_store(path: str | os.PathLike) -> ImageFeatures:
    """Load and validate the store at ``path``; any defect raises FeatureError naming the file and field."""
    path = Path(path)
    if not path.is_file():
        raise FeatureError(f"{path}: no feature store there (make one with `python -m cg.features extract`)")
    try:
        with safe_open(str(path), framework="pt") as handle:
            header = handle.metadata() or {}
            tensors = {name: handle.get_tensor(name) for name in handle.keys()}
    except (SafetensorError, OSError) as err:
        raise FeatureError(f"{path}: not a readable feature store ({err}); delete it and extract again") from err
    if header.get("format") != FORMAT:
        raise FeatureError(f"{path}: field 'format' is {header.get('format')!r}, expected {FORMAT!r}")
    if set(tensors) != set(TENSOR_FIELDS):
        raise FeatureError(f"{path}: tensors {sorted(tensors)}, expected {sorted(TENSOR_FIELDS)}")
    parsed = {name: _parse_json(path, header, name) for name in (*LIST_FIELDS, "meta")}
    features = ImageFeatures(**tensors, **parsed)
    validate(features, str(path))
    return features


def write_store(path: str | os.PathLike, features: ImageFeatures) -> None:
    """Validate ``features`` and write them to ``path`` atomically (a reader sees the old file or the new one)."""
    path = Path(path)
    validate(features, str(path))
    header = {"format": FORMAT, **{name: json.dumps(getattr(features, name)) for name in LIST_FIELDS}}
    header["meta"] = json.dumps(features.meta)
    tensors = {name: getattr(features, name).detach().cpu().contiguous() for name in TENSOR_FIELDS}
    atomic_write_bytes(path, save_safetensors(tensors, metadata=header))


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """:func:`~cg.outputs.write_atomically`, a folder that cannot be written a ``FeatureError`` naming it
    (``paths.cache_dir``, ``paths.features_dir`` or ``extract.store``)."""
    try:
        write_atomically(path, data)
    except OSError as error:
        raise FeatureError(f"{path}: cannot write into {path.parent} ({error.strerror or error}); check "
                           "paths.cache_dir (CG_CACHE_DIR), paths.features_dir and extract.store") from None


def store_stem(model: str, weights: str, image_size: int | None = None) -> str:
    """Filesystem-safe '<model>__<weights id>[__px<size>]': the file stem of a (model, weights) store."""
    size = f"__px{image_size}" if image_size else ""
    return _UNSAFE.sub("-", f"{model}__{weights}{size}")


def validate(features: ImageFeatures, source: str) -> None:
    """Check dtypes, shapes, counts and names; raise FeatureError naming ``source`` and the bad field."""
    for name in TENSOR_FIELDS:
        _check_tensor(source, name, getattr(features, name))
    dims = {name: getattr(features, name).shape[1] for name in TENSOR_FIELDS}
    if len(set(dims.values())) != 1:
        raise FeatureError(f"{source}: feature widths differ {dims}, expected one d for all")
    if not isinstance(features.meta, dict):
        raise FeatureError(f"{source}: field 'meta' is {type(features.meta).__name__}, expected a dict")
    declared = features.meta.get("dim")
    if declared is not None and declared != dims["images"]:
        raise FeatureError(f"{source}: field 'meta.dim' is {declared}, but the features are {dims['images']}-d")
    _check_rows(source, features)
    _check_names(source, features)
    try:
        json.dumps(features.meta)
    except (TypeError, ValueError) as err:
        raise FeatureError(f"{source}: field 'meta' must be a JSON-serialisable dict ({err})") from err


def _check_tensor(source: str, name: str, value: Any) -> None:
    if not isinstance(value, torch.Tensor) or value.dtype != torch.float32 or value.ndim != 2:
        got = f"{value.dtype} of shape {tuple(value.shape)}" if isinstance(value, torch.Tensor) else type(value)
        raise FeatureError(f"{source}: field {name!r} is {got}, expected a 2-d float32 tensor")
    if not torch.isfinite(value).all():
        raise FeatureError(f"{source}: field {name!r} holds NaN or infinite values")


def _check_rows(source: str, features: ImageFeatures) -> None:
    """Per-image lists: one entry per row of ``images``, well-formed values."""
    n = features.images.shape[0]
    for name in ("image_objects", "image_ids", "image_hashes", "image_splits"):
        _check_list(source, name, getattr(features, name), n, "images", allow_none=name == "image_splits")
    bad_hash = next((h for h in features.image_hashes if not _SHA256.fullmatch(h)), None)
    if bad_hash is not None:
        raise FeatureError(f"{source}: field 'image_hashes' has {bad_hash!r}, expected 64 lowercase hex digits")
    bad_split = next((s for s in features.image_splits if s is not None and s not in SPLITS), None)
    if bad_split is not None:
        raise FeatureError(f"{source}: field 'image_splits' has {bad_split!r}, expected one of {SPLITS} or null")
    _check_unique(source, "image_ids", features.image_ids)


def _check_names(source: str, features: ImageFeatures) -> None:
    """Room and object names: one per text row, unique, and every image's object among them."""
    _check_list(source, "room_names", features.room_names, features.rooms.shape[0], "rooms")
    _check_list(source, "object_names", features.object_names, features.object_text.shape[0], "object_text")
    _check_unique(source, "room_names", features.room_names)
    _check_unique(source, "object_names", features.object_names)
    unknown = sorted(set(features.image_objects) - set(features.object_names))
    if unknown:
        raise FeatureError(f"{source}: field 'image_objects' names {unknown[:5]} missing from 'object_names'")


def _check_list(source: str, name: str, values: Any, n: int, rows_of: str, allow_none: bool = False) -> None:
    if not isinstance(values, list):
        raise FeatureError(f"{source}: field {name!r} is {type(values).__name__}, expected a list")
    if len(values) != n:
        raise FeatureError(f"{source}: field {name!r} has {len(values)} entries, expected {n} (rows of {rows_of!r})")
    bad = [v for v in values if not (isinstance(v, str) or (allow_none and v is None))]
    if bad:
        raise FeatureError(f"{source}: field {name!r} holds {bad[0]!r}, expected strings")


def _check_unique(source: str, name: str, values: Sequence[str]) -> None:
    if dupes := repeated(values):
        raise FeatureError(f"{source}: field {name!r} repeats {dupes[:5]}, expected unique values")


def _parse_json(path: Path, header: dict[str, str], name: str) -> Any:
    if name not in header:
        raise FeatureError(f"{path}: field {name!r} missing from the store header")
    try:
        return json.loads(header[name])
    except json.JSONDecodeError as err:
        raise FeatureError(f"{path}: field {name!r} is not valid JSON ({err})") from err
