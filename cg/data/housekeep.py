"""Housekeep human annotations, object split and baseline scores (``housekeep/``).

All arrays are re-indexed to ``objects()`` (rows) and ``rooms()`` (columns);
names are matched after :func:`cg.data.loaders.normalise_name` (Housekeep's
RoBERTa files spell names with spaces).
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import yaml

from cg.data import loaders
from cg.data.errors import DataError
from cg.data.fetch import require
from cg.data.loaders import normalise_name
from cg.data.safe_pickle import load_pickled_npy

ANNOTATIONS_FILE = "housekeep/amt_data/data.npy"
SPLITS_FILE = "housekeep/amt_data/splits.yaml"
SCORE_NAMES = ("glove-cm", "roberta-cm", "zs-mlm")
SPLIT_NAMES = ("train", "val", "test")
# libyaml's safe loader where PyYAML was built with it: the same values in a tenth of the pure-Python one's ~5 ms
_SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


@dataclass(frozen=True)
class HousekeepAnnotations:
    """Human placement ranks from Housekeep's AMT study.

    ``ranks``: int64 ``(128, 269, 10)`` indexed [room|receptacle, object, annotator]:
    positive = a correct place (1 strongest), negative = where it is found
    misplaced, 0 = implausible. ``objects``: the 269 names, equal to
    ``objects()`` (the file's object axis is reordered to it if it differs).
    ``receptacles``: ``(room, receptacle)`` per first-axis row, rooms from ``rooms()``.
    """

    ranks: np.ndarray
    objects: list[str]
    receptacles: list[tuple[str, str]]


@dataclass(frozen=True)
class HousekeepScores:
    """One Housekeep language baseline: ``scores`` float64 ``(269, 17)`` in ``objects()`` x ``rooms()`` order.

    ``dropped_rooms``: the file's rooms that are not in ``rooms()`` (their columns are discarded).
    """

    scores: np.ndarray
    dropped_rooms: list[str]


def housekeep_annotations() -> HousekeepAnnotations:
    """Load ``amt_data/data.npy`` (dict ``ranks``, ``objects``, ``room_receptacles``) via the safe unpickler."""
    raw = load_pickled_npy(require(ANNOTATIONS_FILE))
    raw = _fields(raw, ANNOTATIONS_FILE, ("ranks", "objects", "room_receptacles"))
    room_of = {normalise_name(room): room for room in loaders.rooms()}
    receptacles = [_receptacle(str(item), room_of) for item in raw["room_receptacles"]]
    names = [str(name) for name in raw["objects"]]
    ranks = np.asarray(raw["ranks"])
    if ranks.shape[:2] != (len(receptacles), len(names)) or ranks.ndim != 3 or ranks.dtype.kind not in "iu":
        raise DataError(
            f"{ANNOTATIONS_FILE}: field 'ranks' is {ranks.dtype} {ranks.shape}, "
            f"expected integers of shape ({len(receptacles)}, {len(names)}, annotators)"
        )
    canonical = loaders.objects()
    rows = _order(names, canonical, ANNOTATIONS_FILE, "objects")
    return HousekeepAnnotations(ranks[:, rows, :].astype(np.int64), canonical, receptacles)


def housekeep_split() -> dict[str, list[str]]:
    """Housekeep's object split ``{"train": 110, "val": 27, "test": 132 names}``, a partition of ``objects()``."""
    try:
        raw = yaml.load(require(SPLITS_FILE).read_text(encoding="utf-8"), Loader=_SAFE_LOADER)  # noqa: S506 (safe)
    except yaml.YAMLError as error:
        raise DataError(f"{SPLITS_FILE}: expected plain YAML ({' '.join(str(error).split())})") from None
    splits = _fields(raw.get("objects") if isinstance(raw, Mapping) else None, f"{SPLITS_FILE} 'objects'", SPLIT_NAMES)
    result = {split: [str(name) for name in splits[split]] for split in SPLIT_NAMES}
    named = [name for split in SPLIT_NAMES for name in result[split]]
    known, found = set(loaders.objects()), set(named)
    unknown, twice, missing = sorted(found - known), loaders.repeated(named), sorted(known - found)
    if unknown or twice or missing:
        raise DataError(
            f"{SPLITS_FILE}: expected every object in exactly one split; "
            f"unknown objects {unknown}, in two splits {twice}, in none {missing}"
        )
    return result


def housekeep_scores(name: str) -> HousekeepScores:
    """Object-room scores of a Housekeep baseline (one of :data:`SCORE_NAMES`), restricted to ``rooms()``.

    ``zs-mlm`` scores 20 rooms; the 3 not in ``rooms()`` are dropped and listed.
    """
    if name not in SCORE_NAMES:
        raise ValueError(f"unknown Housekeep score set {name!r}; valid names: {', '.join(SCORE_NAMES)}")
    rel_path = f"housekeep/all_scores/{name}/or_scores.npy"
    raw = _fields(load_pickled_npy(require(rel_path)), rel_path, ("scores", "objects", "rooms"))
    file_objects = [str(item) for item in raw["objects"]]
    file_rooms = [str(item) for item in raw["rooms"]]
    scores = np.asarray(raw["scores"], dtype=np.float64)
    if scores.shape != (len(file_objects), len(file_rooms)):
        raise DataError(
            f"{rel_path}: field 'scores' has shape {scores.shape}, expected ({len(file_objects)}, {len(file_rooms)})"
        )
    rows = _order(file_objects, loaders.objects(), rel_path, "objects")
    canonical_rooms = loaders.rooms()
    columns = _order(file_rooms, canonical_rooms, rel_path, "rooms", allow_extra=True)
    known = {normalise_name(room) for room in canonical_rooms}
    dropped = [room for room in file_rooms if normalise_name(room) not in known]
    return HousekeepScores(scores[np.ix_(rows, columns)], dropped)


def _fields(raw: Any, where: str, keys: Sequence[str]) -> Mapping[str, Any]:
    if not isinstance(raw, Mapping) or any(key not in raw for key in keys):
        found = sorted(map(str, raw)) if isinstance(raw, Mapping) else type(raw).__name__
        raise DataError(f"{where}: expected a dict with keys {list(keys)}, found {found}")
    return raw


def _receptacle(item: str, room_of: Mapping[str, str]) -> tuple[str, str]:
    room, bar, receptacle = item.partition("|")
    if not bar or normalise_name(room) not in room_of:
        raise DataError(
            f"{ANNOTATIONS_FILE}: room_receptacles entry {item!r} is not 'room|receptacle' with a room of rooms()"
        )
    return room_of[normalise_name(room)], receptacle


def _order(names: list[str], canonical: list[str], where: str, field: str, allow_extra: bool = False) -> np.ndarray:
    """Indices ``idx`` with ``normalise(names[idx[i]]) == normalise(canonical[i])``; DataError if names don't match."""
    position = {normalise_name(name): i for i, name in enumerate(names)}
    if len(position) != len(names):
        raise DataError(f"{where}: field {field!r} repeats a name (after normalising case and spaces)")
    wanted = [normalise_name(name) for name in canonical]
    missing = [name for name, key in zip(canonical, wanted) if key not in position]
    extra = sorted(set(position) - set(wanted))
    if missing or (extra and not allow_extra):
        raise DataError(f"{where}: field {field!r} lacks {missing} and has unexpected {extra}")
    return np.array([position[key] for key in wanted], dtype=np.int64)
