"""Typed loaders for the CLIPGraphs release files.

Every loader reads its file through :func:`cg.data.fetch.require`, so the first
use fetches (and verifies) it from the configured source. Nothing is cached
between calls: each returns fresh objects. Bad file content raises DataError
naming the file, the field and what was expected; an invalid argument (an
unknown embedding name, say) raises ValueError listing the valid values.

Orders: ``objects()`` (269) is the row order and ``rooms()`` (17) the column
order of every object x room array in ``cg.data``.
"""
from __future__ import annotations

import json
import re
from collections import Counter
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np
import torch

from cg.data.errors import DataError
from cg.data.fetch import require
from cg.data.manifest import load_manifest
from cg.data.safe_pickle import load_pickled_npy, load_tensors

EMBEDDING_NAMES = ("clip_ViT-H_14", "clip_RN50", "clip_convnext_base", "roberta", "glove")
OBJECTS_FILE = "clipgraphs/objects.txt"
ROOMS_FILE = "clipgraphs/rooms.txt"
GROUND_TRUTH_FILE = "clipgraphs/all_obj_rel.npy"
CHECKPOINT_FILE = "clipgraphs/model2.pth"
KEYS_FILE = "clipgraphs/keys.json"


def normalise_name(name: str) -> str:
    """Canonical spelling of an object or room name: lower case, runs of spaces/underscores -> ``_``."""
    return re.sub(r"[\s_]+", "_", name.strip().lower())


def objects() -> list[str]:
    """The 269 object names, in the row order of every object x room array."""
    return _name_list(OBJECTS_FILE)


def rooms() -> list[str]:
    """The 17 room names, in the row order of the room embeddings (and column order of score matrices)."""
    return _name_list(ROOMS_FILE)


def ground_truth() -> dict[str, str]:
    """Object -> its one ground-truth room, keys in ``objects()`` order.

    Read from ``all_obj_rel.npy`` (a dict room -> [objects]); DataError unless
    every object of ``objects()`` is in exactly one room of ``rooms()``.
    """
    raw = load_pickled_npy(require(GROUND_TRUTH_FILE))
    if not isinstance(raw, Mapping):
        raise DataError(f"{GROUND_TRUTH_FILE}: expected a dict room -> [objects], found {type(raw).__name__}")
    known_rooms, known_objects = set(rooms()), objects()
    room_of: dict[str, str] = {}
    for room, members in raw.items():
        if room not in known_rooms:
            raise DataError(f"{GROUND_TRUTH_FILE}: room {room!r} is not in {ROOMS_FILE}")
        if not isinstance(members, list):
            raise DataError(
                f"{GROUND_TRUTH_FILE}: room {room!r} maps to a {type(members).__name__}, expected a list of objects"
            )
        for name in members:
            if name in room_of:
                raise DataError(
                    f"{GROUND_TRUTH_FILE}: object {name!r} is in rooms {room_of[name]!r} and {room!r}, expected one"
                )
            room_of[str(name)] = str(room)
    unknown = sorted(set(room_of) - set(known_objects))
    missing = [name for name in known_objects if name not in room_of]
    if unknown or missing:
        raise DataError(
            f"{GROUND_TRUTH_FILE}: objects not in {OBJECTS_FILE}: {unknown}; objects with no room: {missing}"
        )
    return {name: room_of[name] for name in known_objects}


def ground_truth_matrix() -> np.ndarray:
    """Bool ``(269, 17)``: ``[i, j]`` is True iff room ``rooms()[j]`` is the truth for ``objects()[i]``."""
    room_index = {room: j for j, room in enumerate(rooms())}
    truth = ground_truth()
    matrix = np.zeros((len(truth), len(room_index)), dtype=bool)
    matrix[np.arange(len(truth)), [room_index[room] for room in truth.values()]] = True
    return matrix


def text_embeddings(name: str) -> tuple[torch.Tensor, torch.Tensor]:
    """Float32 text embeddings ``(objects (269, d), rooms (17, d))`` for one of :data:`EMBEDDING_NAMES`.

    ``d`` is 1024 for clip_ViT-H_14 and clip_RN50, 512 for the others. Rows are
    in ``objects()`` / ``rooms()`` order. Some GloVe object rows are all zeros.
    """
    if name not in EMBEDDING_NAMES:
        raise ValueError(f"unknown text embedding {name!r}; valid names: {', '.join(EMBEDDING_NAMES)}")
    object_rows = _matrix(f"clipgraphs/input_embeddings/all_objs_{name}.pt", len(objects()))
    room_rows = _matrix(f"clipgraphs/input_embeddings/room_{name}.pt", len(rooms()))
    if object_rows.shape[1] != room_rows.shape[1]:
        raise DataError(f"{name} embeddings: objects are {object_rows.shape[1]}-d but rooms {room_rows.shape[1]}-d")
    return object_rows, room_rows


def released_checkpoint() -> dict[str, torch.Tensor]:
    """The released GCN state dict (``model2.pth``: ViT-H/14 input, 1024 -> 128), on CPU."""
    state = load_tensors(require(CHECKPOINT_FILE))
    if not isinstance(state, Mapping) or not all(
        isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in state.items()
    ):
        raise DataError(f"{CHECKPOINT_FILE}: expected a state dict of str -> Tensor, found {type(state).__name__}")
    return dict(state)


def image_keys() -> list[tuple[str, str, str, str]]:
    """``(category, object, split, image_name)`` of each IRONA test image (2,675), in file order."""
    raw = json.loads(require(KEYS_FILE).read_text(encoding="utf-8"))
    if not isinstance(raw, list):
        raise DataError(
            f"{KEYS_FILE}: expected a list of [category, object, split, image_name], found {type(raw).__name__}"
        )
    for index, row in enumerate(raw):
        if not (isinstance(row, list) and len(row) == 4 and all(isinstance(x, str) for x in row)):
            raise DataError(
                f"{KEYS_FILE}: row {index} is {row!r}, expected 4 strings [category, object, split, image_name]"
            )
    return [tuple(row) for row in raw]


def object_categories() -> dict[str, str]:
    """Object -> its coarse category (``apparel``, ``toy``, ...), from the rows of ``keys.json``; an object
    with no IRONA image there (guitar) is absent. DataError if an object has two categories."""
    known, category = set(objects()), {}
    for group, name, _, _ in image_keys():
        name = normalise_name(name)
        if category.setdefault(name, group) != group:
            raise DataError(
                f"{KEYS_FILE}: object {name!r} is in categories {category[name]!r} and {group!r}, expected one"
            )
    unknown = sorted(set(category) - known)
    if unknown:
        raise DataError(f"{KEYS_FILE}: objects {unknown[:5]} are not in {OBJECTS_FILE}")
    return category


def feature_file(rel_path: str) -> Path:
    """Verified cache path of a large per-image feature file (fetched on first use).

    Valid paths are the manifest's large entries, e.g.
    ``clipgraphs/input_embeddings/val_27_input/val27_clip_ViT-H_14_features.npy``;
    load one with :func:`cg.data.load_pickled_npy`.
    """
    valid = [entry.path for entry in load_manifest() if entry.large]
    if rel_path not in valid:
        raise ValueError(f"{rel_path!r} is not a large feature file; valid paths: {', '.join(valid)}")
    return require(rel_path)


def _name_list(rel_path: str) -> list[str]:
    names = require(rel_path).read_text(encoding="utf-8").splitlines()
    blank = [i + 1 for i, name in enumerate(names) if not name.strip()]
    if blank:
        raise DataError(f"{rel_path}: lines {blank} are blank, expected one name per line")
    if twice := repeated(names):
        raise DataError(f"{rel_path}: names {twice} occur more than once, expected each once")
    return names


def repeated(names: Iterable[str]) -> list[str]:
    """The names that occur more than once, sorted (a count per name: every job reads the lists ~15 times)."""
    return sorted(name for name, count in Counter(names).items() if count > 1)


def _matrix(rel_path: str, rows: int) -> torch.Tensor:
    tensor = load_tensors(require(rel_path))
    if not isinstance(tensor, torch.Tensor) or tensor.ndim != 2 or tensor.shape[0] != rows:
        found = tuple(tensor.shape) if isinstance(tensor, torch.Tensor) else type(tensor).__name__
        raise DataError(f"{rel_path}: expected a ({rows}, d) tensor, found {found}")
    return tensor.float()
