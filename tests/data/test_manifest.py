"""The shipped manifest, its parser, git blob ids, and cache/source path resolution."""
from __future__ import annotations

from pathlib import Path

import pytest

from cg.data import DataError, git_blob_sha1, load_manifest
from cg.data.paths import cache_dir, check_source, source_location

HEADER = "path\tgit_blob_sha1\tbytes\tsha256\tsource_url\n"
GOOD_ROW = f"a/b.txt\t{'0' * 40}\t3\t{'1' * 64}\thttps://example.org/b.txt\n"


def test_git_blob_sha1_matches_git() -> None:
    # Values from `git hash-object`.
    assert git_blob_sha1(b"") == "e69de29bb2d1d6434b8b29ae775ad8c2e48c5391"
    assert git_blob_sha1(b"hello\n") == "ce013625030ba8dba906f756967f9e9ca394464a"


def test_shipped_manifest_has_the_mirror_facts(data_mirror: Path) -> None:
    shipped = load_manifest()
    assert shipped == load_manifest(data_mirror / "MANIFEST.tsv")
    assert len(shipped) == 28
    large = [entry for entry in shipped if entry.large]
    assert len(large) == 3 and all(entry.sha256 is None and entry.path.endswith("_features.npy") for entry in large)
    for entry in shipped:
        if not entry.large:
            data = (data_mirror / entry.path).read_bytes()
            assert (len(data), git_blob_sha1(data)) == (entry.bytes, entry.git_blob_sha1), entry.path


@pytest.mark.parametrize(
    ("row", "message"),
    [
        (GOOD_ROW.replace("a/b.txt", "../b.txt"), "must be relative"),
        (GOOD_ROW.replace("a/b.txt", "/abs/b.txt"), "must be relative"),
        (GOOD_ROW.replace("0" * 40, "xyz"), "git_blob_sha1"),
        (GOOD_ROW.replace("\t3\t", "\t-\t"), "both"),
        (GOOD_ROW.replace("\t3\t", "\tthree\t"), "bytes 'three'"),
        (GOOD_ROW.replace("1" * 64, "abc"), "sha256"),
        ("a\tb\n", "2 fields"),
        (GOOD_ROW + GOOD_ROW, "listed twice"),
    ],
)
def test_malformed_manifest_rows_name_line_and_field(tmp_path: Path, row: str, message: str) -> None:
    path = tmp_path / "manifest.tsv"
    path.write_text(HEADER + row)
    with pytest.raises(DataError, match=message) as info:
        load_manifest(path)
    assert f"{path}:2" in str(info.value) or f"{path}:3" in str(info.value)


def test_manifest_header_checked(tmp_path: Path) -> None:
    path = tmp_path / "manifest.tsv"
    path.write_text("path\tbytes\n")
    with pytest.raises(DataError, match="header"):
        load_manifest(path)


def test_cache_dir_from_arg_env_and_home(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    assert cache_dir(tmp_path / "x") == tmp_path / "x"
    monkeypatch.setenv("CG_DATA_DIR", str(tmp_path / "env"))
    assert cache_dir() == tmp_path / "env"
    monkeypatch.delenv("CG_DATA_DIR")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache_dir() == tmp_path / "home" / ".cache" / "cg" / "data"


def test_source_locations(tmp_path: Path) -> None:
    entry = load_manifest()[0]
    assert source_location(entry, None) == entry.source_url
    assert source_location(entry, str(tmp_path)) == tmp_path / "clipgraphs" / "objects.txt"
    assert source_location(entry, "http://127.0.0.1:8/mirror/") == "http://127.0.0.1:8/mirror/clipgraphs/objects.txt"
    assert source_location(entry, tmp_path.as_uri()) == f"{tmp_path.as_uri()}/clipgraphs/objects.txt"
    with pytest.raises(DataError, match="neither a directory nor"):
        check_source(str(tmp_path / "absent"))
