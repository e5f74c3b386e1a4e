"""Extraction: encode an image folder and the room/object names with an open_clip model into a store.

Config (``conf/extract/default.yaml``, plus ``arch.*``, ``images``, ``seed``, ``paths.features_dir``):
see that file for every key. A rerun reuses the per-image cache and encodes only new or changed images.
"""
from __future__ import annotations

import logging
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any, Callable

import torch
from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException
from tqdm import tqdm

from cg.config import compose
from cg.config.validation import validate
from cg.features.cache import FeatureCache
from cg.features.encoders import ClipEncoder, EncoderSpec, load_encoder, weights_id
from cg.features.errors import FeatureError
from cg.features.images import ImageEntry, UnreadableImage, decode_rgb, discover_images, sha256_hex
from cg.features.store import ImageFeatures, store_stem, write_store

log = logging.getLogger(__name__)


@dataclass
class ExtractSummary:
    """What a run did: the store written, images encoded vs taken from the cache, and what it skipped.

    ``skipped`` lists (image_id, reason) of unreadable images; ``skipped_folders`` the top-level
    folders that are not known objects; ``ignored_files`` counts files without an image suffix.
    """

    store: Path
    images: int
    encoded: int
    reused: int
    skipped: list[tuple[str, str]] = field(default_factory=list)
    skipped_folders: list[str] = field(default_factory=list)
    ignored_files: int = 0


@dataclass
class _Prepared:
    """One image after reading: its hash, and either a cached feature, pixels to encode, or an error."""

    entry: ImageEntry
    content_hash: str | None = None
    feature: torch.Tensor | None = None
    pixels: torch.Tensor | None = None
    error: str | None = None


def compose_config(overrides: list[str]) -> DictConfig:
    """``conf/config.yaml`` composed with Hydra overrides such as ``arch=rn50 images=/data/irona``, checked."""
    cfg = compose(overrides)
    validate(cfg)
    return cfg


def encoder_spec(cfg: DictConfig) -> EncoderSpec:
    """The model to load, from ``arch.*``, ``seed`` and ``extract.{image_size,device,precision}``."""
    return EncoderSpec(model=cfg.arch.model, pretrained=cfg.arch.pretrained, weights=cfg.arch.weights,
                       image_size=cfg.extract.image_size, seed=cfg.seed, device=cfg.extract.device,
                       precision=cfg.extract.precision)


def store_path(cfg: DictConfig, weights: str | None = None) -> Path:
    """``extract.store``, else ``<paths.features_dir>/<model>__<weights id>[__px<size>].safetensors``.

    ``weights`` is the weights id when already known (it hashes the weights file otherwise).
    """
    if cfg.extract.store:
        return Path(cfg.extract.store)
    spec = encoder_spec(cfg)
    stem = store_stem(spec.model, weights or weights_id(spec), spec.image_size)
    return Path(cfg.paths.features_dir) / f"{stem}.safetensors"


def extract_features(cfg: DictConfig) -> ExtractSummary:
    """Encode ``cfg.images`` and the room/object names; write the store; return what was done."""
    try:
        return _extract(cfg)
    except OmegaConfBaseException as err:
        raise FeatureError(f"config: {err}") from err


@dataclass(frozen=True)
class _Settings:
    """The validated ``extract.*`` values (and ``images``) one run uses."""

    images: str
    objects: list[str] | None  # None: every top-level folder is an object
    rooms: list[str]
    templates: dict[str, list[str]]
    batch_size: int
    workers: int
    max_pixels: int | None
    mapping: str | None
    cache_dir: Path

    @classmethod
    def of(cls, cfg: DictConfig) -> _Settings:
        if not cfg.images:
            raise FeatureError("images=DIR is required: an image folder laid out as <object>/<image>.<ext>")
        x = cfg.extract
        return cls(
            images=str(cfg.images), objects=_names(x.objects, "objects"), rooms=_names(x.rooms, "rooms"),
            templates={key: _templates(x[key], key) for key in ("room_templates", "object_templates")},
            batch_size=_positive(x.batch_size, "batch_size"), workers=_positive(x.workers, "workers"),
            max_pixels=None if x.max_pixels is None else _positive(x.max_pixels, "max_pixels"),
            mapping=x.mapping, cache_dir=Path(x.cache_dir))


def _extract(cfg: DictConfig) -> ExtractSummary:
    settings = _Settings.of(cfg)
    found = discover_images(settings.images, set(settings.objects) if settings.objects else None, settings.mapping)
    encoder = load_encoder(encoder_spec(cfg))
    cache = FeatureCache(settings.cache_dir / encoder.key, encoder.key)
    rooms = encoder.encode_texts(settings.rooms, settings.templates["room_templates"], settings.batch_size, cache)
    if cfg.arch.dim is not None and rooms.shape[1] != cfg.arch.dim:
        raise FeatureError(f"arch.dim={cfg.arch.dim}, but {cfg.arch.model} gives {rooms.shape[1]}-d features")
    rows, encoded, skipped = _encode_images(found.entries, encoder, cache, settings)
    if not rows:
        raise FeatureError(f"images={settings.images}: none of the {len(found.entries)} images could be read")
    features = _assemble(rows, rooms, encoder, settings, settings.objects or sorted({e.object for e in found.entries}),
                         cache)
    summary = ExtractSummary(store_path(cfg, encoder.weights_id), len(rows), encoded, len(rows) - encoded, skipped,
                             found.skipped_folders, found.ignored_files)
    write_store(summary.store, features)
    if found.skipped_folders:
        log.warning("skipped %d folders that are not known objects: %s", len(found.skipped_folders),
                    found.skipped_folders[:10])
    log.info("%s: %d images (%d encoded, %d from the cache), %d unreadable skipped", summary.store,
             summary.images, summary.encoded, summary.reused, len(summary.skipped))
    return summary


def _assemble(rows: list[_Prepared], rooms: torch.Tensor, encoder: ClipEncoder, settings: _Settings,
              object_names: list[str], cache: FeatureCache) -> ImageFeatures:
    """The store's content: image rows in discovery order, room text (R, d), object text (O, d), provenance."""
    templates = settings.templates
    return ImageFeatures(
        images=torch.stack([row.feature for row in rows]),
        image_objects=[row.entry.object for row in rows], image_ids=[row.entry.image_id for row in rows],
        image_hashes=[row.content_hash for row in rows], image_splits=[row.entry.split for row in rows],
        rooms=rooms, room_names=settings.rooms,
        object_text=encoder.encode_texts(object_names, templates["object_templates"], settings.batch_size, cache),
        object_names=object_names,
        meta={**encoder.meta(), "dim": rooms.shape[1], **templates, "source": "extract",
              "images": settings.images, "mapping": settings.mapping, "image_hashes": "sha256 of the image file"},
    )


def _encode_images(entries: list[ImageEntry], encoder: ClipEncoder, cache: FeatureCache,
                   settings: _Settings) -> tuple[list[_Prepared], int, list[tuple[str, str]]]:
    """Features for every readable entry (in order), how many were encoded now, and the skipped ones."""
    prepare = partial(_prepare, cache=cache, preprocess=encoder.preprocess, max_pixels=settings.max_pixels)
    rows, skipped, encoded, batch_size = [], [], 0, settings.batch_size
    with ThreadPoolExecutor(settings.workers) as pool, tqdm(total=len(entries), unit="img", disable=None) as bar:
        for start in range(0, len(entries), batch_size):
            # One batch at a time bounds memory: decoded pixels never pile up ahead of the model.
            chunk = list(pool.map(prepare, entries[start:start + batch_size]))
            encoded += _encode_pending(chunk, encoder, cache)
            for row in chunk:
                if row.error:
                    log.warning("skipped %s: %s", row.entry.path, row.error)
                    skipped.append((row.entry.image_id, row.error))
            rows.extend(row for row in chunk if row.feature is not None)
            bar.update(len(chunk))
    return rows, encoded, skipped


def _encode_pending(chunk: list[_Prepared], encoder: ClipEncoder, cache: FeatureCache) -> int:
    """Encode the rows that have pixels, cache their features (one shard), and return how many."""
    pending = [row for row in chunk if row.pixels is not None]
    if pending:
        batch = encoder.encode_images(torch.stack([row.pixels for row in pending]))
        for row, feature in zip(pending, batch):
            row.feature, row.pixels = feature, None  # drop the pixels: only features are kept for the run
        cache.add({row.content_hash: row.feature for row in pending})
    return len(pending)


def _prepare(entry: ImageEntry, cache: FeatureCache, preprocess: Callable[[Any], torch.Tensor],
             max_pixels: int | None) -> _Prepared:
    try:
        data = entry.path.read_bytes()
    except OSError as err:
        return _Prepared(entry, error=f"cannot read the file: {err}")
    row = _Prepared(entry, content_hash=sha256_hex(data))
    row.feature = cache.get(row.content_hash)
    if row.feature is None:
        try:
            row.pixels = preprocess(decode_rgb(data, max_pixels))
        except UnreadableImage as err:
            row.error = str(err)
    return row


def _names(value: Any, key: str) -> list[str] | None:
    """extract.objects / extract.rooms: 'data' (cg.data's list), 'folders' (objects only: None), or a list."""
    if isinstance(value, ListConfig) and value and all(isinstance(name, str) for name in value):
        return list(value)
    if value == "folders" and key == "objects":
        return None
    if value == "data":
        from cg import data  # lazy: the release files are fetched only when asked for

        try:
            return data.objects() if key == "objects" else data.rooms()
        except data.DataError as err:
            raise FeatureError(f"extract.{key}=data: {err}; or pass a list of names") from err
    expected = "data, folders or a list of names" if key == "objects" else "data or a list of names"
    raise FeatureError(f"extract.{key}={OmegaConf.to_container(value) if isinstance(value, ListConfig) else value!r}:"
                       f" expected {expected}")


def _templates(value: Any, key: str) -> list[str]:
    templates = list(value) if isinstance(value, ListConfig) else []
    if not templates or not all(isinstance(t, str) and t.count("{}") == 1 for t in templates):
        raise FeatureError(f"extract.{key}: expected a non-empty list of strings each holding one '{{}}'")
    return templates


def _positive(value: Any, key: str) -> int:
    if not isinstance(value, int) or value < 1:
        raise FeatureError(f"extract.{key}={value!r}: expected a positive integer")
    return value
