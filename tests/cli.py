"""Running the project's commands as a user does: a fresh interpreter, from the repository root, with a
plain environment (PATH, HOME, the data mirror, a scratch store and output folder) and nothing that
``conftest.py`` imports or patches."""
from __future__ import annotations

import json
import os
import shlex
import sqlite3
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from hydra_plugins.cg_launchers import THREAD_VARIABLES

ROOT = Path(__file__).resolve().parents[1]
MIRROR = Path(os.environ.get("CG_DATA_SOURCE") or ROOT.parent / "shared" / "data").resolve()
TINY_CLIP = {  # an open_clip architecture of 32-d features, small enough to build and run in milliseconds
    "embed_dim": 32,
    "vision_cfg": {"image_size": 32, "layers": 2, "width": 64, "patch_size": 8, "head_width": 32},
    "text_cfg": {"context_length": 77, "vocab_size": 49408, "width": 64, "heads": 2, "layers": 2},
}


def tiny_clip_dir(path: Path) -> Path:
    """An open_clip model folder (``arch.model=local-dir:PATH``) of the tiny architecture, no weights."""
    path.mkdir(parents=True, exist_ok=True)
    (path / "open_clip_config.json").write_text(json.dumps({"model_cfg": TINY_CLIP}))
    return path


@dataclass(frozen=True)
class User:
    """A user's shell: where their data cache, feature cache, outputs and MLflow store live."""

    home: Path

    @property
    def store(self) -> Path:
        return self.home / "mlflow.db"

    @property
    def uri(self) -> str:
        return f"sqlite:///{self.store}"

    @property
    def outputs(self) -> Path:
        return self.home / "outputs"

    def env(self) -> dict[str, str]:
        return {"PATH": os.environ["PATH"], "HOME": os.environ["HOME"], "LANG": "C.UTF-8",
                "PYTHONPATH": str(ROOT),  # what scripts/env.sh exports
                "CG_DATA_SOURCE": str(MIRROR), "CG_DATA_DIR": str(self.home / "data"),
                "CG_CACHE_DIR": str(self.home / "cache"), "CG_OUTPUT_DIR": str(self.outputs),
                "MLFLOW_TRACKING_URI": self.uri,
                # the cores this test may use: a worker of the parallel suite has its share (tests/conftest.py)
                **{name: os.environ[name] for name in THREAD_VARIABLES if name in os.environ}}

    def run(self, line: str, expect: int | None = 0, timeout: float = 600,
            env: dict[str, str] | None = None, cwd: Path = ROOT) -> subprocess.CompletedProcess:
        """Run the command ``line`` as written in the README (``python`` is this interpreter), with the
        variables ``env`` set as the user would export them (``MLFLOW_TRACKING_URI`` of a server, ...), in
        ``cwd`` (the checkout unless said)."""
        argv = shlex.split(line)
        argv[0] = sys.executable if argv[0] == "python" else argv[0]
        done = subprocess.run(argv, cwd=cwd, env={**self.env(), **(env or {})}, capture_output=True, text=True,
                              timeout=timeout)
        if expect is not None:
            assert done.returncode == expect, f"{line}\nrc={done.returncode}\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
        return done

    def runs(self, sql: str = "1 = 1") -> list[dict]:
        """Rows of the store's run table (plain sqlite: no MLflow client in the test process)."""
        if not self.store.exists():
            return []
        with sqlite3.connect(self.store) as connection:
            connection.row_factory = sqlite3.Row
            return [dict(row) for row in connection.execute(f"select * from runs where {sql}")]

    def training(self) -> int:
        """How many runs are RUNNING and past their first evaluation after epoch 0 (0 while MLflow is still
        making the store's tables)."""
        try:
            with sqlite3.connect(self.store) as connection:
                return connection.execute("select count(distinct r.run_uuid) from runs r join metrics m on "
                                          "m.run_uuid = r.run_uuid where r.status = 'RUNNING' and "
                                          "m.key = 'val_mAP' and m.step > 0").fetchone()[0]
        except sqlite3.OperationalError:
            return 0

    def params(self, run_uuid: str) -> dict[str, str]:
        with sqlite3.connect(self.store) as connection:
            return dict(connection.execute("select key, value from params where run_uuid = ?", (run_uuid,)))

    def tags(self, run_uuid: str) -> dict[str, str]:
        with sqlite3.connect(self.store) as connection:
            return dict(connection.execute("select key, value from tags where run_uuid = ?", (run_uuid,)))

    def metric(self, run_uuid: str, key: str) -> float:
        with sqlite3.connect(self.store) as connection:
            (value,), = connection.execute("select value from latest_metrics where run_uuid = ? and key = ?",
                                           (run_uuid, key))
        return value


def one_line_error(done: subprocess.CompletedProcess, *parts: str) -> None:
    """The command failed on bad input the way every ``cg`` command must: exit 2, one line, no traceback."""
    assert done.returncode == 2, done.stderr[-3000:]
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), done.stderr[-3000:]
    for part in parts:
        assert part in lines[0], lines[0]

