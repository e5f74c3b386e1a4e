"""Where the data cache lives and where files are fetched from.

* Cache: ``dest`` argument, else env ``CG_DATA_DIR``, else ``~/.cache/cg/data``.
* Source: ``source`` argument, else env ``CG_DATA_SOURCE``, else each entry's
  pinned ``source_url``. A source is a local directory laid out like the
  manifest paths, or a base URL (http, https or file) holding ``<base>/<path>``.
"""
from __future__ import annotations

import os
from pathlib import Path
from urllib.parse import quote, urlsplit

from cg.data.errors import DataError
from cg.data.manifest import ManifestEntry

CACHE_ENV = "CG_DATA_DIR"
SOURCE_ENV = "CG_DATA_SOURCE"
URL_SCHEMES = ("http", "https", "file")


def cache_dir(dest: str | Path | None = None) -> Path:
    """The cache root (not created here); DataError if it names a file."""
    chosen = dest if dest is not None else os.environ.get(CACHE_ENV) or Path.home() / ".cache" / "cg" / "data"
    root = Path(chosen).expanduser().absolute()
    if root.exists() and not root.is_dir():
        where = "--dest" if dest is not None else CACHE_ENV if os.environ.get(CACHE_ENV) else "the default cache"
        raise DataError(f"{where} {root}: is a file, expected a folder for the data cache")
    return root


def cached_path(entry: ManifestEntry, dest: str | Path | None = None) -> Path:
    """Where ``entry`` lives in the cache."""
    return cache_dir(dest).joinpath(*entry.path.split("/"))


def resolve_source(source: str | Path | None = None) -> str | None:
    """The configured source (argument, then env), or None for the pinned URLs."""
    chosen = source if source is not None else os.environ.get(SOURCE_ENV)
    return str(chosen) if chosen else None


def check_source(source: str | None) -> None:
    """Raise DataError unless ``source`` is None, a URL of a known scheme, or an existing directory."""
    if source is None or _is_url(source) or Path(source).expanduser().is_dir():
        return
    raise DataError(
        f"data source {source!r} is neither a directory nor a {'/'.join(URL_SCHEMES)} URL "
        f"(set by --source or {SOURCE_ENV})"
    )


def source_location(entry: ManifestEntry, source: str | None) -> str | Path:
    """The URL (str) or local file (Path) to read ``entry`` from."""
    if source is None:
        if not _is_url(entry.source_url):
            raise DataError(f"{entry.path}: source_url {entry.source_url!r} is not a {'/'.join(URL_SCHEMES)} URL")
        return entry.source_url
    check_source(source)
    if _is_url(source):
        return source.rstrip("/") + "/" + quote(entry.path)
    return Path(source).expanduser().joinpath(*entry.path.split("/"))


def _is_url(text: str) -> bool:
    return urlsplit(text).scheme in URL_SCHEMES
