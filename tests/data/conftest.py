"""Fixtures for cg.data tests: an isolated cache, a verified copy of the mirror, small editable mirrors, an HTTP source."""
from __future__ import annotations

import functools
import shutil
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from types import ModuleType

import pytest

from cg.data import ManifestEntry, fetch, load_manifest

SMALL_FILES = ("clipgraphs/objects.txt", "clipgraphs/rooms.txt", "clipgraphs/all_obj_rel.npy")


@dataclass(frozen=True)
class SmallMirror:
    """A writable copy of a few mirror files and the manifest restricted to them."""

    root: Path
    manifest: tuple[ManifestEntry, ...]

    def file(self, rel_path: str) -> Path:
        return self.root / rel_path


def serve(monkeypatch: pytest.MonkeyPatch, module: ModuleType, rel_path: str, fake: Path) -> None:
    """Serve ``fake`` as the cache's ``rel_path`` to ``module``'s loaders; other files come from the real cache."""
    real = module.require
    monkeypatch.setattr(module, "require", lambda rel: fake if rel == rel_path else real(rel))


@pytest.fixture(autouse=True)
def _isolated_cache(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """Never touch the user's ~/.cache from a test."""
    monkeypatch.setenv("CG_DATA_DIR", str(tmp_path / "default-cache"))


@pytest.fixture(scope="session")
def mirror_cache(tmp_path_factory: pytest.TempPathFactory, data_mirror: Path) -> Path:
    """A cache holding every non-large file, fetched once per session from the mirror."""
    cache = tmp_path_factory.mktemp("mirror-cache")
    fetch(source=data_mirror, dest=cache, progress=False)
    return cache


@pytest.fixture
def data_env(monkeypatch: pytest.MonkeyPatch, data_mirror: Path, mirror_cache: Path) -> Path:
    """CG_DATA_SOURCE -> the mirror, CG_DATA_DIR -> the session cache; returns the cache."""
    monkeypatch.setenv("CG_DATA_SOURCE", str(data_mirror))
    monkeypatch.setenv("CG_DATA_DIR", str(mirror_cache))
    return mirror_cache


@pytest.fixture
def small_mirror(tmp_path: Path, data_mirror: Path) -> SmallMirror:
    """Copies of :data:`SMALL_FILES` under ``tmp_path/src``, free to corrupt."""
    root = tmp_path / "src"
    for rel_path in SMALL_FILES:
        (root / rel_path).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(data_mirror / rel_path, root / rel_path)
    manifest = tuple(entry for entry in load_manifest() if entry.path in SMALL_FILES)
    return SmallMirror(root, manifest)


class _QuietHandler(SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args: object) -> None:
        pass


@pytest.fixture
def http_server(monkeypatch: pytest.MonkeyPatch) -> Iterator[Callable[[Path], str]]:
    """``start(directory) -> base URL`` serving ``directory`` on 127.0.0.1; servers stop at teardown."""
    for name in ("http_proxy", "HTTP_PROXY", "https_proxy", "HTTPS_PROXY", "all_proxy", "ALL_PROXY"):
        monkeypatch.delenv(name, raising=False)
    running: list[tuple[ThreadingHTTPServer, threading.Thread]] = []

    def start(directory: Path) -> str:
        server = ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(_QuietHandler, directory=str(directory)))
        thread = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
        thread.start()
        running.append((server, thread))
        return f"http://127.0.0.1:{server.server_address[1]}"

    yield start
    for server, thread in running:
        server.shutdown()
        server.server_close()
        thread.join(timeout=5)
