"""Synthetic data for tests and demos: feature stores with learnable structure, and IRONA-style image trees."""
from __future__ import annotations

import hashlib
import math
import os
from pathlib import Path

import numpy as np
import torch
from PIL import Image

from cg.features.errors import FeatureError
from cg.features.store import ImageFeatures, write_store

OBJECT_SPREAD = 0.6  # how far an object's direction strays from its room's (norm of the offset)
IMAGE_NOISE = 0.5  # how far an image's feature strays from its object's text direction


def synth_store(
    path: str | os.PathLike,
    objects: list[str],
    rooms: list[str],
    images_per_object: int,
    dim: int,
    seed: int,
    splits: tuple[str, ...] | None = None,
    object_room: dict[str, str] | None = None,
) -> ImageFeatures:
    """Write and return a store whose structure a GCN can learn.

    Rooms get random unit directions (R, dim). Each object's text feature is its room's direction plus
    noise when ``object_room`` maps it (so objects of one room cluster), else a random unit vector.
    Each image feature is its object's text feature plus noise, L2-normalised: ``images`` is
    (len(objects) * images_per_object, dim). Image j of an object gets split ``splits[j % len(splits)]``
    (None without ``splits``); ids are ``<object>/<j>.jpg``; hashes are sha256 of the feature row (no image bytes).
    """
    generator = torch.Generator().manual_seed(seed)
    room_dirs = _unit(torch.randn(len(rooms), dim, generator=generator))
    object_text = _object_directions(objects, rooms, room_dirs, object_room, generator)
    per_image = object_text.repeat_interleave(images_per_object, dim=0)
    images = _unit(per_image + IMAGE_NOISE * torch.randn(per_image.shape, generator=generator) / math.sqrt(dim))
    features = ImageFeatures(
        images=images,
        image_objects=[name for name in objects for _ in range(images_per_object)],
        image_ids=[f"{name}/{j}.jpg" for name in objects for j in range(images_per_object)],
        image_hashes=[hashlib.sha256(row.numpy().tobytes()).hexdigest() for row in images],
        image_splits=[splits[j % len(splits)] if splits else None for _ in objects for j in range(images_per_object)],
        rooms=room_dirs,
        room_names=list(rooms),
        object_text=object_text,
        object_names=list(objects),
        meta={"model": "synthetic", "pretrained": None, "weights_id": f"synthetic-seed{seed}", "dim": dim,
              "source": "synth_store", "seed": seed, "object_room": object_room},
    )
    write_store(path, features)
    return features


def _object_directions(
    objects: list[str],
    rooms: list[str],
    room_dirs: torch.Tensor,
    object_room: dict[str, str] | None,
    generator: torch.Generator,
) -> torch.Tensor:
    """(O, dim) unit vectors: near the object's room direction when mapped, random otherwise."""
    noise = torch.randn(len(objects), room_dirs.shape[1], generator=generator)
    if object_room is None:
        return _unit(noise)
    missing = [name for name in objects if name not in object_room]
    unknown = sorted({room for room in object_room.values() if room not in rooms})
    if missing or unknown:
        raise FeatureError(f"object_room: objects without a room {missing[:5]}, rooms not in 'rooms' {unknown[:5]}")
    index = torch.tensor([rooms.index(object_room[name]) for name in objects])
    return _unit(room_dirs[index] + OBJECT_SPREAD * noise / math.sqrt(room_dirs.shape[1]))


def _unit(rows: torch.Tensor) -> torch.Tensor:
    return rows / rows.norm(dim=1, keepdim=True)


def synth_tree(out: str | os.PathLike, objects: list[str], images_per_object: int, seed: int,
               size: int = 64) -> list[Path]:
    """Write ``<out>/<object>/<j>.jpg`` (size x size RGB) for every object; return the paths written.

    Each object has its own two colours and stripe orientation/frequency, each image its own stripe
    phase and pixel noise, so image features differ between objects more than within one.
    """
    if images_per_object < 1 or size < 8 or not objects:
        raise FeatureError(f"synth: need objects, images_per_object >= 1 and size >= 8 "
                           f"(got {len(objects)} objects, {images_per_object}, {size})")
    paths = []
    for index, name in enumerate(objects):
        folder = Path(out) / name
        folder.mkdir(parents=True, exist_ok=True)
        style = np.random.default_rng([seed, index])
        colours, angle, frequency = style.uniform(0, 255, (2, 3)), style.uniform(0, math.pi), style.uniform(1, 6)
        for j in range(images_per_object):
            pixels = _stripes(colours, angle, frequency, size, np.random.default_rng([seed, index, j]))
            paths.append(folder / f"{j}.jpg")
            Image.fromarray(pixels).save(paths[-1], quality=90)
    return paths


def _stripes(colours: np.ndarray, angle: float, frequency: float, size: int, rng: np.random.Generator) -> np.ndarray:
    """(size, size, 3) uint8: a sine grating blending the two colours, with a random phase and noise."""
    y, x = np.mgrid[0:size, 0:size] / size
    phase = rng.uniform(0, 2 * math.pi)
    wave = 0.5 + 0.5 * np.sin(2 * math.pi * frequency * (x * math.cos(angle) + y * math.sin(angle)) + phase)
    blend = wave[..., None] * colours[0] + (1 - wave[..., None]) * colours[1]
    return np.clip(blend + rng.normal(0, 12, (size, size, 3)), 0, 255).astype(np.uint8)
