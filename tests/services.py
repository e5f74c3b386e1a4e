"""Real servers on loopback and free ports, stopped afterwards, for the scale-out tests and
``benchmarks/scaleout.py``: a throwaway PostgreSQL cluster (Debian's server programs, ``initdb`` +
``pg_ctl``) and ``mlflow server`` started with the README's command (``scripts/tracking_server.sh``)."""
from __future__ import annotations

import glob
import json
import os
import pwd
import shutil
import signal
import socket
import subprocess
import tempfile
import time
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from tests.cli import ROOT


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Unavailable(RuntimeError):
    """This machine cannot run the service (the message says what is missing)."""


def postgres_bin() -> Path | None:
    """The folder of Debian's PostgreSQL server programs (the newest installed), or of ``pg_ctl`` on PATH."""
    found = shutil.which("pg_ctl")
    if found:
        return Path(found).resolve().parent
    versions = sorted(glob.glob("/usr/lib/postgresql/*/bin/pg_ctl"), key=lambda p: int(Path(p).parts[-3]))
    return Path(versions[-1]).parent if versions else None


@dataclass(frozen=True)
class Postgres:
    port: int
    bindir: Path

    def url(self, database: str) -> str:
        return f"postgresql://cg@127.0.0.1:{self.port}/{database}"

    def create_database(self, name: str) -> str:
        """A new empty database, made as the README says (``createdb -h HOST -U cg NAME``); returns its URL."""
        argv = [str(self.bindir / "createdb"), "-h", "127.0.0.1", "-p", str(self.port), "-U", "cg", name]
        subprocess.run(argv, check=True, capture_output=True, timeout=60)
        return self.url(name)


@contextmanager
def postgres() -> Iterator[Postgres]:
    """A PostgreSQL cluster of its own (user ``cg``, trust auth, loopback only, no fsync), removed afterwards;
    as root, it belongs to the ``postgres`` user."""
    bindir = postgres_bin()
    if bindir is None:
        raise Unavailable("PostgreSQL is not installed (apt-get install -y postgresql)")
    as_user: list[str] = []
    root = Path(tempfile.mkdtemp(prefix="cg-postgres-"))  # not under pytest's root-only tmp folders
    if os.geteuid() == 0:  # PostgreSQL refuses to run as root
        try:
            owner = pwd.getpwnam("postgres")
        except KeyError:
            raise Unavailable("running as root, and there is no 'postgres' user to run PostgreSQL as") from None
        os.chown(root, owner.pw_uid, owner.pw_gid)
        as_user = ["runuser", "-u", "postgres", "--"]
    data, port = root / "data", free_port()

    def pg(*argv: str) -> None:
        done = subprocess.run([*as_user, str(bindir / argv[0]), *argv[1:]], capture_output=True, text=True, timeout=180)
        if done.returncode:
            raise RuntimeError(f"{argv[0]} failed ({done.returncode}):\n{done.stdout}{done.stderr}")

    try:
        pg("initdb", "-D", str(data), "-U", "cg", "-A", "trust", "-E", "UTF8", "--no-sync")
        options = f"-c listen_addresses=127.0.0.1 -p {port} -k {root} -c fsync=off -c synchronous_commit=off"
        pg("pg_ctl", "-D", str(data), "-l", str(root / "log"), "-o", options, "-w", "-t", "120", "start")
        try:
            yield Postgres(port, bindir)
        finally:
            pg("pg_ctl", "-D", str(data), "-m", "fast", "-w", "stop")
    finally:
        shutil.rmtree(root, ignore_errors=True)


@contextmanager
def tracking_server(backend: str, artifacts: Path, log: Path) -> Iterator[str]:
    """``bash scripts/tracking_server.sh`` over ``backend``, artifacts served from ``artifacts``; yields its URL."""
    port = free_port()
    command = ["bash", str(ROOT / "scripts" / "tracking_server.sh"), "--backend-store-uri", backend,
               "--artifacts-destination", str(artifacts), "--port", str(port)]
    with open(log, "w") as out:
        server = subprocess.Popen(command, stdout=out, stderr=subprocess.STDOUT, cwd=artifacts.parent,
                                  start_new_session=True)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.time() + 240  # a busy 2-core machine has taken over a minute to bring uvicorn up
        while not _healthy(url):
            if server.poll() is not None or time.time() > deadline:
                raise RuntimeError(f"mlflow server did not start:\n{log.read_text()[-3000:]}")
            time.sleep(0.5)
        yield url
    finally:
        stop_group(server)


def stop_group(process: subprocess.Popen) -> None:
    """Stop a process started in a session of its own and everything it started (a server's workers)."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(process.pid, sig)
        except ProcessLookupError:
            break
        try:
            process.wait(timeout=30)
            break
        except subprocess.TimeoutExpired:
            continue


def _healthy(url: str) -> bool:
    try:
        with urllib.request.urlopen(f"{url}/health", timeout=2):
            return True
    except OSError:
        return False


def api(url: str, endpoint: str, body: dict | None = None, method: str = "POST") -> dict:
    """A call of the tracking server's REST API."""
    data = json.dumps(body).encode() if body is not None else None
    request = urllib.request.Request(f"{url}/api/2.0/mlflow/{endpoint}", data=data, method=method,
                                     headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(request, timeout=30) as response:
        return json.load(response)
