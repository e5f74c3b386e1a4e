"""The pinned list of data files: where each comes from and how to verify it.

``manifest.tsv`` (shipped in this package) has one row per file with the columns
``path`` (relative to the cache root), ``git_blob_sha1``, ``bytes``, ``sha256``
and ``source_url``. ``bytes``/``sha256`` are ``-`` for large files that exist
upstream but were never mirrored; their git blob id still verifies a download.
"""
from __future__ import annotations

import hashlib
import re
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path, PurePosixPath

from cg.data.errors import DataError

COLUMNS = ("path", "git_blob_sha1", "bytes", "sha256", "source_url")
_SHA1 = re.compile(r"[0-9a-f]{40}")
_SHA256 = re.compile(r"[0-9a-f]{64}")


@dataclass(frozen=True)
class ManifestEntry:
    """One pinned file (fields = manifest columns). ``bytes``/``sha256`` are None for large, unmirrored files."""

    path: str
    git_blob_sha1: str
    bytes: int | None
    sha256: str | None
    source_url: str

    def __post_init__(self) -> None:
        parts = PurePosixPath(self.path).parts
        # A path escaping the cache root would let a manifest overwrite arbitrary files.
        if not parts or PurePosixPath(self.path).is_absolute() or ".." in parts or "\\" in self.path:
            raise DataError(f"manifest path {self.path!r} must be relative, without '..'")

    @property
    def large(self) -> bool:
        """True for files whose size is unknown (not mirrored, fetched only on request)."""
        return self.bytes is None


def git_blob_sha1(data: bytes) -> str:
    """The id git gives a file's bytes: sha1 of ``b"blob <len>\\0" + data``."""
    return hashlib.sha1(b"blob %d\0" % len(data) + data).hexdigest()


def default_manifest_path() -> Path:
    """The ``manifest.tsv`` shipped with this package."""
    return Path(str(resources.files("cg.data").joinpath("manifest.tsv")))


def load_manifest(path: Path | None = None) -> tuple[ManifestEntry, ...]:
    """Parse a manifest TSV (default: the shipped one) into entries, in file order.

    Raises DataError naming the line and field of any malformed row.
    """
    path = default_manifest_path() if path is None else Path(path)
    lines = path.read_text(encoding="utf-8").splitlines()
    header = tuple(lines[0].split("\t")) if lines else ()
    if header != COLUMNS:
        raise DataError(f"{path}: header is {header}, expected {COLUMNS}")
    entries: list[ManifestEntry] = []
    seen: set[str] = set()
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        entry = _parse_row(line, f"{path}:{number}")
        if entry.path in seen:
            raise DataError(f"{path}:{number}: path {entry.path!r} is listed twice")
        seen.add(entry.path)
        entries.append(entry)
    return tuple(entries)


def find_entry(rel_path: str, manifest: Sequence[ManifestEntry]) -> ManifestEntry:
    """The entry for ``rel_path``; DataError if the manifest has none."""
    for entry in manifest:
        if entry.path == rel_path:
            return entry
    raise DataError(f"{rel_path}: not in the data manifest ({len(manifest)} entries)")


def _parse_row(line: str, where: str) -> ManifestEntry:
    fields = line.split("\t")
    if len(fields) != len(COLUMNS):
        raise DataError(f"{where}: {len(fields)} fields, expected {len(COLUMNS)} ({', '.join(COLUMNS)})")
    rel, blob, size, sha256, url = fields
    if not _SHA1.fullmatch(blob):
        raise DataError(f"{where}: git_blob_sha1 {blob!r} is not 40 lowercase hex digits")
    if (size == "-") != (sha256 == "-"):
        raise DataError(f"{where}: bytes {size!r} and sha256 {sha256!r} must both be known or both '-'")
    if size != "-" and not size.isdigit():
        raise DataError(f"{where}: bytes {size!r} is not a non-negative integer or '-'")
    if sha256 != "-" and not _SHA256.fullmatch(sha256):
        raise DataError(f"{where}: sha256 {sha256!r} is not 64 lowercase hex digits or '-'")
    try:
        return ManifestEntry(
            path=rel,
            git_blob_sha1=blob,
            bytes=None if size == "-" else int(size),
            sha256=None if sha256 == "-" else sha256,
            source_url=url,
        )
    except DataError as error:
        raise DataError(f"{where}: {error}") from None
