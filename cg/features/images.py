"""Finding the images of an IRONA-style folder and decoding any of them into RGB.

Layout: ``<root>/<object>/<image>.<ext>`` (deeper folders inside an object folder are searched too);
the object is the top-level folder name, and an image under ``<object>/<split>/`` with split one of
train/val/test (the release's own nesting) gets that split, any other image none. Top-level folders
that are not known objects are skipped and counted (so stray folders such as ``__MACOSX`` do not
stop a run); files whose suffix is not an image suffix are ignored and counted. Any other layout is
described by a CSV mapping file with a header ``path,object`` and an optional ``split`` column,
paths relative to the root; a bad row there is an error, since the mapping was written on purpose.

Decoding policy: CMYK, palette, grayscale and 1-bit images are converted to RGB; transparent images
are composited onto white; 16-bit ('I;16*') and 32-bit integer ('I') images are read as 16-bit
intensities and scaled to 8 bits (value / 257) rather than clipped; float ('F') images go through
Pillow's conversion; EXIF orientation is not applied (nor is it by open_clip's preprocessing).
Images with more than ``max_pixels`` pixels (default Pillow's ``Image.MAX_IMAGE_PIXELS``, ~89 MP)
are downscaled while decoding (JPEG DCT scaling, then a thumbnail) to fit in ``max_pixels``; images
Pillow refuses as decompression bombs (over twice its limit), truncated, corrupt or unknown files
raise :class:`UnreadableImage`, which extraction turns into a skip with a count.
"""
from __future__ import annotations

import csv
import hashlib
import io
import math
import re
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

import numpy as np
from PIL import Image

from cg.features.errors import FeatureError
from cg.features.store import SPLITS

IMAGE_SUFFIXES = frozenset({".jpg", ".jpeg", ".png", ".bmp", ".gif", ".webp", ".tif", ".tiff"})
ALPHA_BACKGROUND = (255, 255, 255, 255)
WIDE_INTEGER_MODES = frozenset({"I", "I;16", "I;16L", "I;16B", "I;16N"})
ALPHA_MODES = frozenset({"RGBA", "RGBa", "LA", "La", "PA"})
_DECODE_ERRORS = (OSError, ValueError, SyntaxError, EOFError, Image.DecompressionBombError)


class UnreadableImage(FeatureError):
    """An image file that cannot be decoded; the message says why."""


@dataclass(frozen=True)
class ImageEntry:
    """One image to encode: its file, id (posix path relative to the root), object and split (or None)."""

    path: Path
    image_id: str
    object: str
    split: str | None = None


@dataclass
class Discovery:
    """What :func:`discover_images` found: the images, skipped top-level folders and ignored files."""

    entries: list[ImageEntry]
    skipped_folders: list[str] = field(default_factory=list)
    ignored_files: int = 0


def discover_images(root: str | Path, known_objects: set[str] | None = None,
                    mapping: str | Path | None = None) -> Discovery:
    """List the images under ``root`` (sorted by id); ``known_objects=None`` accepts every folder as an object."""
    root = Path(root)
    if not root.is_dir():
        raise FeatureError(f"images={root}: not a folder (expected <object>/<image>.<ext> inside)")
    found = _from_mapping(root, Path(mapping), known_objects) if mapping else _from_tree(root, known_objects)
    if not found.entries:
        skipped = found.skipped_folders
        hint = (f"; skipped {len(skipped)} folders that are not known objects, e.g. {skipped[:5]}: "
                "for another layout pass extract.mapping=CSV") if skipped else ""
        raise FeatureError(f"images={root}: no images found (expected <object>/<image>.<ext> with a suffix in "
                           f"{sorted(IMAGE_SUFFIXES)}){hint}")
    return found


def _from_tree(root: Path, known_objects: set[str] | None) -> Discovery:
    found = Discovery(entries=[])
    for child in sorted(root.iterdir()):
        if not child.is_dir():
            found.ignored_files += 1
        elif known_objects is not None and child.name not in known_objects:
            found.skipped_folders.append(child.name)
        else:
            for file in sorted(path for path in child.rglob("*") if path.is_file()):
                if file.suffix.lower() in IMAGE_SUFFIXES:
                    parts = file.relative_to(child).parts
                    split = parts[0] if len(parts) > 1 and parts[0] in SPLITS else None
                    found.entries.append(ImageEntry(file, file.relative_to(root).as_posix(), child.name, split))
                else:
                    found.ignored_files += 1
    return found


def _from_mapping(root: Path, mapping: Path, known_objects: set[str] | None) -> Discovery:
    try:
        rows = list(csv.DictReader(io.StringIO(mapping.read_text(encoding="utf-8"))))
    except (OSError, UnicodeDecodeError) as err:
        raise FeatureError(f"extract.mapping={mapping}: cannot read it ({err})") from err
    if not rows or not {"path", "object"} <= set(rows[0]):
        raise FeatureError(f"extract.mapping={mapping}: expected a CSV with a header 'path,object[,split]' and rows")
    entries, seen = [], set()
    for line, row in enumerate(rows, start=2):
        entry = _mapping_entry(root, row)
        problem = _mapping_problem(entry, known_objects, seen)
        if problem:
            raise FeatureError(f"extract.mapping={mapping}, line {line}: {problem}")
        seen.add(entry.image_id)
        entries.append(entry)
    return Discovery(entries=sorted(entries, key=lambda entry: entry.image_id))


def _mapping_entry(root: Path, row: dict[str, str | None]) -> ImageEntry:
    relative = PurePosixPath((row.get("path") or "").strip())
    split = (row.get("split") or "").strip() or None
    return ImageEntry(root / relative, relative.as_posix(), (row.get("object") or "").strip(), split)


def _mapping_problem(entry: ImageEntry, known_objects: set[str] | None, seen: set[str]) -> str | None:
    if entry.image_id in ("", ".") or not entry.path.is_file():
        return f"path {entry.image_id!r} is not a file under the image folder"
    if entry.image_id in seen:
        return f"path {entry.image_id!r} is listed twice"
    if not entry.object or (known_objects is not None and entry.object not in known_objects):
        return f"object {entry.object!r} is not a known object"
    if entry.split is not None and entry.split not in SPLITS:
        return f"split {entry.split!r} is not one of {SPLITS} (or empty)"
    return None


def sha256_hex(data: bytes) -> str:
    """The content hash that keys cached features: sha256 of the file's bytes, lowercase hex."""
    return hashlib.sha256(data).hexdigest()


def decode_rgb(data: bytes, max_pixels: int | None = None) -> Image.Image:
    """Decode image file bytes into an 8-bit RGB image, following the module's policy; raise UnreadableImage."""
    limit = max_pixels or Image.MAX_IMAGE_PIXELS
    try:
        image = Image.open(io.BytesIO(data))
        target = _fit(image.size, limit) if limit and image.width * image.height > limit else None
        if target:
            image.draft("RGB", target)  # JPEG only: decode at 1/2..1/8 scale instead of full size
        rgb = to_rgb(image)
        if target:
            rgb.thumbnail(target)
        return rgb
    except _DECODE_ERRORS as err:
        # Pillow names the buffer it read ("<_io.BytesIO object at 0x...>"); callers name the file itself
        raise UnreadableImage(f"{type(err).__name__}: {_BUFFER.sub('the file', str(err))}") from err


_BUFFER = re.compile(r"<_io\.BytesIO object at 0x[0-9a-fA-F]+>")


def _fit(size: tuple[int, int], limit: int) -> tuple[int, int]:
    """The largest size with ``size``'s aspect ratio and at most ``limit`` pixels."""
    scale = math.sqrt(limit / (size[0] * size[1]))
    return max(1, int(size[0] * scale)), max(1, int(size[1] * scale))


def to_rgb(image: Image.Image) -> Image.Image:
    """Convert a decoded image of any Pillow mode to 8-bit RGB (see the module's policy)."""
    if image.mode in WIDE_INTEGER_MODES:
        # Pillow's own convert clips these to 0..255, which turns most 16-bit images white.
        levels = np.clip(np.asarray(image, dtype=np.float64), 0, 65535) / 257.0
        return Image.fromarray(np.rint(levels).astype(np.uint8)).convert("RGB")
    if image.mode in ALPHA_MODES or (image.mode == "P" and "transparency" in image.info):
        background = Image.new("RGBA", image.size, ALPHA_BACKGROUND)
        return Image.alpha_composite(background, image.convert("RGBA")).convert("RGB")
    return image.convert("RGB")
