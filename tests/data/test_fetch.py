"""fetch / require / verify: sources, idempotence, and bad files at the source or in the cache."""
from __future__ import annotations

import dataclasses
import hashlib
import importlib
import os
import time
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace
from typing import TYPE_CHECKING

import pytest

from cg.data import DataError, fetch, git_blob_sha1, load_manifest, require, verify

if TYPE_CHECKING:  # the fixture's type only; importing conftest at run time is ambiguous across test dirs
    from conftest import SmallMirror

ROOMS = "clipgraphs/rooms.txt"
OBJECTS = "clipgraphs/objects.txt"
# The package re-exports the function fetch(), which shadows the submodule's attribute name.
fetch_module = importlib.import_module("cg.data.fetch")


def flip_byte(path: Path, offset: int = 10) -> None:
    """Change one byte in place, keeping the size."""
    data = bytearray(path.read_bytes())
    data[offset] ^= 0x01
    path.write_bytes(bytes(data))


def snapshot(root: Path) -> dict[str, tuple[bytes, int]]:
    """Bytes and mtime of every file under ``root``, by relative path."""
    return {str(p.relative_to(root)): (p.read_bytes(), p.stat().st_mtime_ns) for p in root.rglob("*") if p.is_file()}


def test_fetch_from_mirror_env_then_idempotent(monkeypatch: pytest.MonkeyPatch, tmp_path: Path, data_mirror: Path) -> None:
    cache = tmp_path / "cache"
    monkeypatch.setenv("CG_DATA_SOURCE", str(data_mirror))
    monkeypatch.setenv("CG_DATA_DIR", str(cache))
    written = fetch(progress=False)
    expected = [cache / e.path for e in load_manifest() if not e.large]
    assert written == expected and len(written) == 25
    before = snapshot(cache)
    # An empty source proves the second run reads nothing: every file is already verified.
    empty = tmp_path / "empty"
    empty.mkdir()
    assert fetch(source=empty, progress=False) == []
    assert snapshot(cache) == before
    assert verify() == expected


def test_fetch_over_http(http_server: Callable[[Path], str], tmp_path: Path, data_mirror: Path) -> None:
    base = http_server(data_mirror)
    written = fetch(source=base, dest=tmp_path / "cache", progress=False)
    assert len(written) == 25
    assert verify(dest=tmp_path / "cache") == written


def test_fetch_from_file_url(small_mirror: SmallMirror, tmp_path: Path) -> None:
    written = fetch(source=small_mirror.root.as_uri(), dest=tmp_path / "cache", manifest=small_mirror.manifest, progress=False)
    assert [p.relative_to(tmp_path / "cache").as_posix() for p in written] == [e.path for e in small_mirror.manifest]
    assert {oct(p.stat().st_mode & 0o777) for p in written} == {"0o644"}  # readable like any download, not 0600


def _break(path: Path, how: str) -> None:
    if how == "flip":
        flip_byte(path)
    elif how == "truncate":
        path.write_bytes(path.read_bytes()[:-7])
    elif how == "append":  # the right bytes, then more: a copy of the known size alone would pass
        path.write_bytes(path.read_bytes() + b"extra\n")
    else:
        path.unlink()


@pytest.mark.parametrize("transport", ["dir", "http"])
@pytest.mark.parametrize("how", ["flip", "truncate", "append", "missing"])
def test_bad_source_file_raises_and_leaves_cache_unharmed(
    small_mirror: SmallMirror, tmp_path: Path, http_server: Callable[[Path], str], how: str, transport: str
) -> None:
    cache = tmp_path / "cache"
    fetch(source=small_mirror.root, dest=cache, manifest=small_mirror.manifest, progress=False)
    (cache / ROOMS).unlink()
    before = snapshot(cache)
    _break(small_mirror.file(ROOMS), how)
    source = small_mirror.root if transport == "dir" else http_server(small_mirror.root)
    with pytest.raises(DataError) as info:
        fetch(source=source, dest=cache, manifest=small_mirror.manifest, progress=False)
    message = str(info.value)
    assert ROOMS in message and "python -m cg.data fetch" in message
    if how != "missing":
        assert "expected 178 bytes, git blob e5bd97e5b40f15d71c8b09b689ea94820f0bc070" in message
    assert snapshot(cache) == before  # no partial rooms.txt, no temp file, other files untouched
    with pytest.raises(DataError, match=ROOMS):
        require(ROOMS, source=source, dest=cache, manifest=small_mirror.manifest)
    assert snapshot(cache) == before


def test_bad_download_does_not_replace_cached_file(small_mirror: SmallMirror, tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    fetch(source=small_mirror.root, dest=cache, manifest=small_mirror.manifest, progress=False)
    flip_byte(cache / ROOMS, offset=3)  # stale cache entry: fetch will try to replace it
    small_mirror.file(ROOMS).write_bytes(small_mirror.file(ROOMS).read_bytes()[:50])
    before = snapshot(cache)
    with pytest.raises(DataError, match="found 50 bytes"):
        fetch(source=small_mirror.root, dest=cache, manifest=small_mirror.manifest, progress=False)
    assert snapshot(cache) == before


def test_a_cache_that_cannot_be_written_names_the_folder_and_the_setting(small_mirror: SmallMirror, tmp_path: Path) -> None:
    (tmp_path / "file").write_text("")
    cache = tmp_path / "file" / "cache"
    with pytest.raises(DataError) as caught:
        fetch(source=small_mirror.root, dest=cache, manifest=small_mirror.manifest, progress=False)
    assert str(caught.value).startswith(f"{len(small_mirror.manifest)} of {len(small_mirror.manifest)} files failed")
    assert f"cannot write into the data cache {cache / 'clipgraphs'} (Not a directory; set CG_DATA_DIR or --dest" in str(caught.value)


def test_fetch_replaces_a_tampered_cached_file(small_mirror: SmallMirror, tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    fetch(source=small_mirror.root, dest=cache, manifest=small_mirror.manifest, progress=False)
    flip_byte(cache / OBJECTS)
    assert fetch(source=small_mirror.root, dest=cache, manifest=small_mirror.manifest, progress=False) == [cache / OBJECTS]
    assert len(verify(dest=cache, manifest=small_mirror.manifest)) == 3


def test_require_refuses_a_tampered_cached_file(small_mirror: SmallMirror, tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    fetch(source=small_mirror.root, dest=cache, manifest=small_mirror.manifest, progress=False)
    flip_byte(cache / OBJECTS)
    tampered = (cache / OBJECTS).read_bytes()
    with pytest.raises(DataError) as info:
        require(OBJECTS, source=small_mirror.root, dest=cache, manifest=small_mirror.manifest)
    assert OBJECTS in str(info.value) and "expected 3199 bytes" in str(info.value) and "found 3199 bytes" in str(info.value)
    assert (cache / OBJECTS).read_bytes() == tampered  # reported, not silently repaired or deleted
    assert require(ROOMS, dest=cache, manifest=small_mirror.manifest) == cache / ROOMS
    with pytest.raises(DataError, match=f"(?s)1 of 3 cached files.*{OBJECTS}"):
        verify(dest=cache, manifest=small_mirror.manifest)


def test_memoised_verification_still_sees_tampering(
    monkeypatch: pytest.MonkeyPatch, small_mirror: SmallMirror, tmp_path: Path
) -> None:
    monkeypatch.setattr(fetch_module, "_RACY_NS", 0)  # memoise even fresh files
    cache = tmp_path / "cache"
    fetch(source=small_mirror.root, dest=cache, manifest=small_mirror.manifest, progress=False)
    assert require(OBJECTS, dest=cache, manifest=small_mirror.manifest) == cache / OBJECTS
    stat = (cache / OBJECTS).stat()
    time.sleep(0.05)  # past the coarse kernel clock tick, so ctime moves
    flip_byte(cache / OBJECTS)
    # Same size and mtime: only the inode change time tells the memo the file changed.
    os.utime(cache / OBJECTS, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    with pytest.raises(DataError, match=OBJECTS):
        require(OBJECTS, dest=cache, manifest=small_mirror.manifest)


def test_a_file_changed_in_the_last_seconds_is_hashed_again_not_memoised(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    path = tmp_path / "rooms.txt"
    path.write_bytes(b"kitchen\n")
    fetch_module._memo_digest.cache_clear()
    digest = fetch_module.file_digest(path)
    assert fetch_module._memo_digest.cache_info().currsize == 0  # fresh: its timestamps may not show the next change
    stat = path.stat()
    later = max(stat.st_mtime_ns, stat.st_ctime_ns) + fetch_module._RACY_NS + 1
    monkeypatch.setattr(fetch_module, "time", SimpleNamespace(time_ns=lambda: later))
    assert fetch_module.file_digest(path) == digest
    assert fetch_module._memo_digest.cache_info().currsize == 1


def test_require_fetches_only_the_missing_file(monkeypatch: pytest.MonkeyPatch, small_mirror: SmallMirror, tmp_path: Path) -> None:
    monkeypatch.setenv("CG_DATA_SOURCE", str(small_mirror.root))
    cache = tmp_path / "cache"
    monkeypatch.setenv("CG_DATA_DIR", str(cache))
    assert require(ROOMS, manifest=small_mirror.manifest) == cache / ROOMS
    assert sorted(snapshot(cache)) == [ROOMS]


def test_require_unknown_path(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="not in the data manifest"):
        require("clipgraphs/nope.txt", source=tmp_path)


def test_large_files_only_on_request(tmp_path: Path, data_mirror: Path) -> None:
    cache = tmp_path / "cache"
    with pytest.raises(DataError, match="3 of 28 files failed") as info:
        fetch(source=data_mirror, dest=cache, include_large=True, progress=False)
    assert "val27_clip_ViT-H_14_features.npy" in str(info.value) and "--include-large" in str(info.value)
    assert len(verify(dest=cache)) == 25  # the other files were still placed


def test_bad_source_string(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="neither a directory nor"):
        fetch(source=str(tmp_path / "absent"), dest=tmp_path / "cache", progress=False)


def _entry(small_mirror: SmallMirror, rel_path: str):
    (entry,) = [e for e in small_mirror.manifest if e.path == rel_path]
    return entry


@pytest.mark.parametrize("field", ["sha256", "git_blob_sha1"])
def test_each_hash_is_checked_on_its_own(small_mirror: SmallMirror, tmp_path: Path, field: str) -> None:
    """A manifest row whose size and other hash match the file but this one does not: refused, in fetch and require."""
    good = _entry(small_mirror, ROOMS)
    other = b"not rooms.txt"
    wrong = hashlib.sha256(other).hexdigest() if field == "sha256" else git_blob_sha1(other)
    bad = dataclasses.replace(good, **{field: wrong})
    cache = tmp_path / "cache"
    with pytest.raises(DataError, match=f"{ROOMS}: the copy read from .* does not match") as info:
        fetch(source=small_mirror.root, dest=cache, manifest=(bad,), progress=False)
    assert wrong in str(info.value)  # the message says which value was expected
    assert not (cache / ROOMS).exists()
    fetch(source=small_mirror.root, dest=cache, manifest=(good,), progress=False)
    with pytest.raises(DataError, match=f"{ROOMS}: cached file .* does not match the manifest"):
        require(ROOMS, dest=cache, manifest=(bad,))
    with pytest.raises(DataError, match=f"(?s)1 of 1 cached files.*{ROOMS}"):
        verify(dest=cache, manifest=(bad,))


def test_a_large_file_is_verified_by_its_blob_id_alone(small_mirror: SmallMirror, tmp_path: Path) -> None:
    """Large rows have no size or sha256: their git blob id is all that stands between a download and use."""
    data = small_mirror.file(ROOMS).read_bytes()
    large = dataclasses.replace(_entry(small_mirror, ROOMS), bytes=None, sha256=None)
    assert large.large and large.git_blob_sha1 == git_blob_sha1(data)
    wrong = dataclasses.replace(large, git_blob_sha1=git_blob_sha1(data + b"\n"))
    with pytest.raises(DataError, match="does not match"):
        fetch(source=small_mirror.root, dest=tmp_path / "cache", include_large=True, manifest=(wrong,), progress=False)
    assert fetch(source=small_mirror.root, dest=tmp_path / "cache", include_large=True, manifest=(large,),
                 progress=False) == [tmp_path / "cache" / ROOMS]
