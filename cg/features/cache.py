"""Feature cache that makes extraction resumable: images by content, text prompts by their words.

``<folder>/<shard>.safetensors`` holds tensors named by image content hash (sha256 hex) or prompt key
(``cg.features.encoders.prompt_key``), each a (d,) float32 feature, with header metadata
``{"encoder": <encoder key>}``. A shard is written atomically
after every encoded batch, so an interrupted run loses at most one batch, and a rerun encodes only
images whose bytes are not cached yet for this (model, weights, precision, image size).
"""
from __future__ import annotations

import hashlib
import logging
from pathlib import Path

import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import save as save_safetensors

from cg.features.store import atomic_write_bytes

log = logging.getLogger(__name__)


class FeatureCache:
    """Content hash -> (d,) float32 feature for one encoder, backed by a folder of shards."""

    def __init__(self, folder: Path, encoder_key: str) -> None:
        """Open (and read) the cache in ``folder``; unreadable or foreign shards are ignored with a warning."""
        self.folder = folder
        self.encoder_key = encoder_key
        self._features: dict[str, torch.Tensor] = {}
        for shard in sorted(folder.glob("*.safetensors")):
            self._features.update(self._read_shard(shard))

    def __len__(self) -> int:
        return len(self._features)

    def get(self, content_hash: str) -> torch.Tensor | None:
        """The cached (d,) feature of the image with this hash, or None."""
        return self._features.get(content_hash)

    def add(self, features: dict[str, torch.Tensor]) -> None:
        """Cache (d,) features by content hash and persist them as one new shard."""
        if not features:
            return
        tensors = {key: value.detach().cpu().float().contiguous() for key, value in features.items()}
        name = hashlib.sha256("".join(sorted(tensors)).encode()).hexdigest()[:24]
        data = save_safetensors(tensors, metadata={"encoder": self.encoder_key})
        atomic_write_bytes(self.folder / f"{name}.safetensors", data)
        self._features.update(tensors)

    def _read_shard(self, shard: Path) -> dict[str, torch.Tensor]:
        try:
            with safe_open(str(shard), framework="pt") as handle:
                if (handle.metadata() or {}).get("encoder") != self.encoder_key:
                    log.warning("%s: cache shard of another encoder, ignored", shard)
                    return {}
                return {key: handle.get_tensor(key) for key in handle.keys()}
        except (SafetensorError, OSError) as err:
            # Its images are encoded again and cached in a new shard.
            log.warning("%s: unreadable cache shard ignored (%s)", shard, err)
            return {}
