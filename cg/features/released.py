"""Importing the released per-image CLIP ViT-H/14 features (three pickled .npy files) into a store.

Each file is a nested dict ``[category][object][split][image_name] -> (d,)`` (or (1, d)) tensor or
array; the three files hold disjoint objects (Housekeep's train 110 / val 27 / test 131 split).
Image ids become ``<category>/<object>/<split>/<image_name>`` (the release's key path, as in
keys.json). The release has no image bytes, so ``image_hashes`` are sha256 of each float32 feature
row (recorded in ``meta``). Values are kept as released, cast to float32.
"""
from __future__ import annotations

import hashlib
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig

from cg.features.errors import FeatureError
from cg.features.store import SPLITS, ImageFeatures, store_stem, write_store

RELEASED_TEXT = "clip_ViT-H_14"  # the only backbone whose per-image features were released
RELEASED_FILES = (
    "clipgraphs/input_embeddings/train_110_input/train110_clip_ViT-H_14_features.npy",
    "clipgraphs/input_embeddings/val_27_input/val27_clip_ViT-H_14_features.npy",
    "clipgraphs/input_embeddings/test_131_input/test131_clip_ViT-H_14_features.npy",
)


def released_to_store(nested: Mapping, rooms_feats: torch.Tensor, room_names: list[str],
                      object_text: torch.Tensor, object_names: list[str], meta: dict[str, Any]) -> ImageFeatures:
    """Convert a loaded nested dict into ImageFeatures: ``images`` (n, d) in the dict's order.

    ``rooms_feats`` (R, d) and ``object_text`` (O, d) are the text features, rows in ``room_names`` /
    ``object_names`` order. Every leaf must be a d-vector, every split one of train/val/test, and
    every object one of ``object_names``; otherwise FeatureError names the leaf's keys.
    """
    dim, known = object_text.shape[1], set(object_names)
    rows, objects, ids, splits = [], [], [], []
    for keys, value in _leaves(nested):
        _, obj, split, _ = keys
        if obj not in known:
            raise FeatureError(f"released features{_where(keys)}: object {obj!r} is not among the object names")
        if split not in SPLITS:
            raise FeatureError(f"released features{_where(keys)}: split {split!r} is not one of {SPLITS}")
        rows.append(_vector(value, dim, keys))
        objects.append(obj)
        ids.append("/".join(keys))
        splits.append(split)
    if not rows:
        raise FeatureError("released features: the nested dict holds no image features")
    images = torch.stack(rows)
    return ImageFeatures(
        images=images, image_objects=objects, image_ids=ids,
        image_hashes=[hashlib.sha256(row.numpy().tobytes()).hexdigest() for row in images],
        image_splits=splits, rooms=torch.as_tensor(rooms_feats).float(), room_names=list(room_names),
        object_text=torch.as_tensor(object_text).float(), object_names=list(object_names),
        meta={**meta, "dim": dim, "source": "released",
              "image_hashes": "sha256 of the float32 feature row (the release has no image bytes)"},
    )


def _leaves(nested: Any) -> Iterator[tuple[tuple[str, str, str, str], Any]]:
    """Yield ((category, object, split, image_name), value) for every leaf, checking each level is a dict."""
    def walk(node: Any, keys: tuple[str, ...]) -> Iterator[tuple[tuple[str, ...], Any]]:
        if len(keys) == 4:
            yield keys, node
            return
        if not isinstance(node, Mapping):
            level = ("category", "object", "split", "image_name")[len(keys)]
            raise FeatureError(f"released features{_where(keys)}: found a {type(node).__name__}, "
                               f"expected a dict keyed by {level}")
        for key, child in node.items():
            yield from walk(child, (*keys, str(key)))

    yield from walk(nested, ())


def _vector(value: Any, dim: int, keys: tuple[str, ...]) -> torch.Tensor:
    if not isinstance(value, (torch.Tensor, np.ndarray)):
        raise FeatureError(f"released features{_where(keys)}: found a {type(value).__name__}, expected a tensor")
    row = torch.as_tensor(value).detach().cpu().float().squeeze()
    if row.shape != (dim,):
        raise FeatureError(f"released features{_where(keys)}: shape {tuple(value.shape)}, expected ({dim},)")
    return row


def _where(keys: tuple[str, ...]) -> str:
    return "".join(f"[{key!r}]" for key in keys)


def import_released(cfg: DictConfig, store: Path | None = None) -> tuple[Path, ImageFeatures]:
    """Fetch (verified) the three released files through cg.data and write them as one store.

    Text features are the released ones of ``cfg.arch.released_text``. The store goes to ``store``
    or ``<paths.features_dir>/<model>__<tag>__released.safetensors``. Returns (path, features).
    """
    if cfg.arch.released_text != RELEASED_TEXT:
        raise FeatureError(f"arch={cfg.arch.name}: per-image features were released for ViT-H/14 only; use --arch vit")
    from cg import data  # lazy: fetching and safe unpickling live in cg.data

    try:
        nested: dict = {}
        for rel_path in RELEASED_FILES:
            _merge(nested, data.load_pickled_npy(data.feature_file(rel_path)), rel_path)
        object_text, rooms = data.text_embeddings(cfg.arch.released_text)
        room_names, object_names = data.rooms(), data.objects()
    except data.DataError as err:
        raise FeatureError(str(err)) from err
    meta = {"model": cfg.arch.model, "pretrained": cfg.arch.pretrained, "weights": None,
            "weights_id": cfg.arch.pretrained, "files": list(RELEASED_FILES),
            "text": f"released {cfg.arch.released_text} text embeddings"}
    features = released_to_store(nested, rooms, room_names, object_text, object_names, meta)
    stem = store_stem(cfg.arch.model, cfg.arch.pretrained)
    path = Path(store) if store else Path(cfg.paths.features_dir) / f"{stem}__released.safetensors"
    write_store(path, features)
    return path, features


def _merge(into: dict, nested: Any, source: str) -> None:
    """Add one file's [category][object] entries to ``into``; an object in two files is an error."""
    if not isinstance(nested, Mapping):
        raise FeatureError(f"{source}: holds a {type(nested).__name__}, expected a dict keyed by category")
    for category, by_object in nested.items():
        if not isinstance(by_object, Mapping):
            raise FeatureError(f"{source}[{category!r}]: found a {type(by_object).__name__}, "
                               "expected a dict keyed by object")
        target = into.setdefault(category, {})
        repeated = sorted(set(target) & set(by_object))
        if repeated:
            raise FeatureError(f"{source}[{category!r}]: objects {repeated[:5]} are also in another released file")
        target.update(by_object)
