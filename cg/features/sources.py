"""Node features for the knowledge graph: the ``features=`` axis.

A source is called with the composed config and returns ``NodeFeatures``: one row per object node (one per object for text, one per image
for images), the room nodes' features and the objects' text features (for text queries at inference).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import torch
import torch.nn.functional as F

from cg import data


@dataclass
class NodeFeatures:
    """Features of object nodes and rooms; ``objects`` is ``data.objects()`` or a subset, rooms ``data.rooms()``.

    x ``(n, d)`` float32; node_object ``(n,)`` long index into ``objects``; node_split, per node, the
    split a released file assigned (or None); rooms ``(R, d)``; object_text ``(O, d)``.
    """

    x: torch.Tensor
    node_object: torch.Tensor
    node_split: list[str | None]
    rooms: torch.Tensor
    object_text: torch.Tensor
    objects: list[str]
    room_names: list[str]
    description: str
    tags: dict[str, str] = field(default_factory=dict)  # provenance a run records as MLflow tags
    blocks: list[tuple[str, slice]] | None = None  # concatenated backbones: each one's name and feature columns

    @property
    def nodes_per_object(self) -> torch.Tensor:
        return torch.bincount(self.node_object, minlength=len(self.objects))

    def checked(self, dim: int) -> NodeFeatures:
        """Self, once every table is ``dim`` wide, finite, and free of all-zero rows (a zero vector has no
        direction: its cosine to every room is 0, so it trains and ranks nothing); else a FeatureError."""
        from cg.features.errors import FeatureError

        for name, table, names in (("node", self.x, [self.objects[i] for i in self.node_object]),
                                   ("room", self.rooms, self.room_names),
                                   ("object text", self.object_text, self.objects)):
            if table.dim() != 2 or table.shape[1] != dim:
                raise FeatureError(f"{self.description}: {name} features are {tuple(table.shape)}, expected "
                                   f"{dim} wide (arch.dim={dim}); is the store for another arch?")
            bad = {"NaN or infinite": ~torch.isfinite(table).all(dim=1), "all-zero": (table == 0).all(dim=1)}
            for what, rows in bad.items():
                if rows.any():
                    first = [names[i] for i in torch.nonzero(rows).flatten()[:3].tolist()]
                    raise FeatureError(f"{self.description}: {int(rows.sum())} {name} rows are {what} "
                                       f"(first: {', '.join(first)}); expected finite, non-zero features")
        return self


@dataclass
class ReleasedText:
    """One node per object: the released CLIP text embedding of its name (rooms: of the room name).

    Several embedding names (an ensemble ``arch``) concatenate their unit-normalised rows, each scaled by
    ``1/sqrt(k)``: a concatenated row has unit norm and its cosine is the mean of the backbones' cosines.
    ``blocks`` then says which columns came from which backbone.
    """

    embeddings: str | list[str]

    def __call__(self, cfg=None) -> NodeFeatures:
        names = [self.embeddings] if isinstance(self.embeddings, str) else list(self.embeddings)
        loaded = [data.text_embeddings(name) for name in names]
        if len(loaded) == 1:
            (objects, rooms), blocks = loaded[0], None
        else:
            scale = len(loaded) ** -0.5
            objects, rooms = (torch.cat([F.normalize(part[i].float(), dim=1) * scale for part in loaded], dim=1)
                              for i in (0, 1))
            ends = torch.cumsum(torch.tensor([part[0].shape[1] for part in loaded]), 0).tolist()
            blocks = [(name, slice(end - part[0].shape[1], end)) for name, part, end in zip(names, loaded, ends)]
        objects_names = data.objects()
        return NodeFeatures(objects, torch.arange(len(objects_names)), [None] * len(objects_names), rooms, objects,
                            objects_names, data.rooms(), f"released text embeddings {' + '.join(names)}",
                            blocks=blocks)


@dataclass
class ImageStoreFeatures:
    """One node per image, read from a feature store.

    ``store=None`` means the store that ``python -m cg.features extract`` writes for ``cfg.arch``. When
    ``cfg.images`` names an image folder, extraction runs first: it is resumable, so only new or changed
    images are encoded. Without a folder the store must exist already.
    """

    store: str | None = None

    def __call__(self, cfg) -> NodeFeatures:
        from cg.features.errors import FeatureError
        from cg.features.extract import extract_features, store_path
        from cg.features.store import read_store

        if cfg.arch.model is None:
            raise FeatureError(f"arch={cfg.arch.name} combines backbones and has no image encoder; "
                             "features=images needs one backbone (arch=vit, rn50 or convnext)")
        skipped = extract_features(cfg).skipped if cfg.images else []
        path = Path(self.store) if self.store else store_path(cfg)
        if not path.is_file():
            raise FeatureError(f"features=images: no feature store at {path}; pass images=DIR to extract it, "
                               "or run python -m cg.features extract (or import-released) first")
        store = read_store(path)
        known = set(data.objects())
        unknown = sorted((set(store.object_names) | set(store.image_objects)) - known)
        if unknown:
            raise FeatureError(f"feature store {path}: objects {unknown[:5]} are not in objects.txt")
        if store.room_names != data.rooms():
            raise FeatureError(f"feature store {path}: room rows {store.room_names} must follow rooms.txt")
        index = {n: i for i, n in enumerate(store.object_names)}
        missing = sorted(set(store.image_objects) - set(index))
        if missing:
            raise FeatureError(f"feature store {path}: images of {missing[:5]} have no object text row")
        node_object = torch.tensor([index[o] for o in store.image_objects])
        tags = {"cg.features.store": str(path), "cg.features.model": str(store.meta.get("model")),
                "cg.features.random_init": str(bool(store.meta.get("random_init"))).lower(),
                "cg.features.images_skipped": str(len(skipped))}
        return NodeFeatures(store.images, node_object, list(store.image_splits), store.rooms, store.object_text,
                            list(store.object_names), store.room_names,
                            f"image features from {path} ({store.meta.get('model')})", tags)
