"""Fetch manifest files into the cache and hand out verified paths.

A file is placed in the cache only after its size and git blob id (and sha256,
where known) match the manifest: it is written to a temporary file in the
target directory, verified, then moved over the target with ``os.replace``, so a
partial or bad download never replaces anything.
"""
from __future__ import annotations

import hashlib
import http.client
import os
import shutil
import tempfile
import time
import urllib.request
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import BinaryIO

from tqdm import tqdm

from cg.data.errors import DataError, refetch_hint
from cg.data.manifest import ManifestEntry, find_entry, load_manifest
from cg.data.paths import cached_path, check_source, resolve_source, source_location

_CHUNK = 1 << 20
_TIMEOUT_S = 60
# Files changed this recently may share a coarse timestamp with their previous
# content, so their digest is not memoised (git's "racy clean" problem).
_RACY_NS = 2_000_000_000


@dataclass(frozen=True)
class Digest:
    """Size and hashes of a file's bytes."""

    size: int
    git_blob_sha1: str
    sha256: str


def fetch(
    source: str | Path | None = None,
    dest: str | Path | None = None,
    include_large: bool = False,
    progress: bool = True,
    manifest: Sequence[ManifestEntry] | None = None,
) -> list[Path]:
    """Bring every manifest file (large ones only if ``include_large``) into the cache.

    Files already cached and verified are skipped; cached files that fail
    verification are replaced by a verified copy. Every file is attempted; if
    any fails, one DataError lists all failures after the others are in place.
    Returns the cache paths that were newly written, in manifest order.
    """
    entries = [e for e in _manifest(manifest) if include_large or not e.large]
    src = resolve_source(source)
    check_source(src)
    written: list[Path] = []
    failures: list[str] = []
    for entry in tqdm(entries, desc="cg.data fetch", unit="file", disable=not progress):
        target = cached_path(entry, dest)
        if target.is_file() and _mismatch(target, entry) is None:
            continue
        try:
            _download(entry, src, target)
        except DataError as error:
            failures.append(str(error))
            continue
        written.append(target)
    if failures:
        raise DataError(f"{len(failures)} of {len(entries)} files failed:\n" + "\n".join(failures))
    return written


def require(
    rel_path: str,
    source: str | Path | None = None,
    dest: str | Path | None = None,
    manifest: Sequence[ManifestEntry] | None = None,
) -> Path:
    """The verified cache path of ``rel_path`` (large entries included).

    A missing file is fetched from the configured source first. A cached file
    that fails verification raises DataError (it is never used silently).
    """
    entry = find_entry(rel_path, _manifest(manifest))
    target = cached_path(entry, dest)
    if not target.is_file():
        _download(entry, resolve_source(source), target)
        return target
    problem = _mismatch(target, entry)
    if problem is not None:
        raise DataError(
            f"{entry.path}: cached file {target} does not match the manifest: {problem}; {refetch_hint(entry.large)}"
        )
    return target


def verify(
    dest: str | Path | None = None,
    include_large: bool = False,
    manifest: Sequence[ManifestEntry] | None = None,
) -> list[Path]:
    """Check every cached manifest file; return their paths or raise DataError listing the bad or missing ones."""
    entries = [e for e in _manifest(manifest) if include_large or not e.large]
    good: list[Path] = []
    problems: list[str] = []
    for entry in entries:
        target = cached_path(entry, dest)
        problem = _mismatch(target, entry) if target.is_file() else "missing"
        if problem is None:
            good.append(target)
        else:
            problems.append(f"{entry.path}: {problem} ({target})")
    if problems:
        summary = f"{len(problems)} of {len(entries)} cached files are missing or bad:"
        raise DataError("\n".join([summary, *problems, refetch_hint(include_large)]))
    return good


def file_digest(path: Path) -> Digest:
    """Size, git blob id and sha256 of a file, memoised while its stat is unchanged and not recent."""
    stat = path.stat()
    if time.time_ns() - max(stat.st_mtime_ns, stat.st_ctime_ns) < _RACY_NS:
        return _digest(str(path), stat.st_size)
    return _memo_digest(str(path), stat.st_ino, stat.st_size, stat.st_mtime_ns, stat.st_ctime_ns)


@lru_cache(maxsize=1024)
def _memo_digest(path: str, _ino: int, size: int, _mtime_ns: int, _ctime_ns: int) -> Digest:
    return _digest(path, size)


def _digest(path: str, size: int) -> Digest:
    blob = hashlib.sha1(b"blob %d\0" % size)
    sha256 = hashlib.sha256()
    read = 0
    with open(path, "rb") as handle:
        while chunk := handle.read(_CHUNK):
            blob.update(chunk)
            sha256.update(chunk)
            read += len(chunk)
    # If the file changed while being read, ``read`` differs from the size in
    # the blob header, so the result cannot match any manifest entry.
    return Digest(read, blob.hexdigest(), sha256.hexdigest())


def _mismatch(path: Path, entry: ManifestEntry) -> str | None:
    """None if ``path`` matches ``entry``, else 'expected ..., found ...'."""
    found = file_digest(path)
    ok = (
        found.git_blob_sha1 == entry.git_blob_sha1
        and (entry.bytes is None or found.size == entry.bytes)
        and (entry.sha256 is None or found.sha256 == entry.sha256)
    )
    if ok:
        return None
    size = "unknown size" if entry.bytes is None else f"{entry.bytes} bytes"
    # a file can differ in its sha256 alone: say so rather than print two equal size/blob pairs
    sha256 = ("", "") if entry.sha256 is None else (f", sha256 {entry.sha256}", f", sha256 {found.sha256}")
    return (
        f"expected {size}, git blob {entry.git_blob_sha1}{sha256[0]}; "
        f"found {found.size} bytes, git blob {found.git_blob_sha1}{sha256[1]}"
    )


def _download(entry: ManifestEntry, source: str | None, target: Path) -> None:
    """Copy ``entry`` from ``source`` to a temp file beside ``target``, verify, then move it into place."""
    location = source_location(entry, source)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        handle, tmp_name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".part")
    except OSError as error:
        raise DataError(f"{entry.path}: cannot write into the data cache {target.parent} ({error.strerror}; "
                        "set CG_DATA_DIR or --dest to a folder you can write)") from None
    tmp = Path(tmp_name)
    try:
        with os.fdopen(handle, "wb") as out:
            _copy(entry, location, out)
        problem = _mismatch(tmp, entry)
        if problem is not None:
            raise DataError(
                f"{entry.path}: the copy read from {location} does not match the manifest: {problem}; "
                f"the cache was left unchanged. Check the source, then {refetch_hint(entry.large)}"
            )
        # mkstemp creates the file 0600; cached data should be readable like any other download.
        os.chmod(tmp, 0o644)
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)


def _copy(entry: ManifestEntry, location: str | Path, out: BinaryIO) -> None:
    try:
        with _open(location) as src:
            _copy_limited(src, out, entry)
    except (OSError, http.client.HTTPException) as error:
        raise DataError(
            f"{entry.path}: could not read {location}: {error}; check the source, then {refetch_hint(entry.large)}"
        ) from error


def _open(location: str | Path) -> BinaryIO:
    if isinstance(location, Path):
        return open(location, "rb")
    return urllib.request.urlopen(location, timeout=_TIMEOUT_S)


def _copy_limited(src: BinaryIO, out: BinaryIO, entry: ManifestEntry) -> None:
    # A known size bounds the copy, so a wrong or hostile source cannot fill the disk.
    limit = None if entry.bytes is None else entry.bytes + 1
    if limit is None:
        shutil.copyfileobj(src, out, _CHUNK)
        return
    while limit > 0 and (chunk := src.read(min(_CHUNK, limit))):
        out.write(chunk)
        limit -= len(chunk)


def _manifest(manifest: Sequence[ManifestEntry] | None) -> Sequence[ManifestEntry]:
    return load_manifest() if manifest is None else manifest
