"""pytest in a forked child of a process that imported the heavy libraries once: a mutant's tests start in a
second instead of the ~10 s torch, mlflow and hydra take to import on this machine. Nothing of ``cg`` or
``tests`` is imported before the fork, so every child reads the mutated source."""
from __future__ import annotations

import importlib
import os
import signal
import sys
import tempfile
import time
import warnings
from pathlib import Path

PRELOAD = ("numpy", "pandas", "scipy.stats", "sklearn.metrics", "torch", "torch_geometric", "mlflow", "hydra",
           "omegaconf", "optuna", "matplotlib", "open_clip", "pytest")


def preload() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name in PRELOAD:
            importlib.import_module(name)
    if any(name == "cg" or name.startswith(("cg.", "tests")) for name in sys.modules):
        raise RuntimeError("cg was imported before the fork: children would not see the mutants")


def run_pytest(tree: Path, args: list[str], env: dict, budget: float) -> tuple[int | None, str]:
    """(pytest's exit code, or None when it ran past ``budget`` seconds and was killed; its output)."""
    with tempfile.TemporaryFile() as log:
        pid = os.fork()
        if pid == 0:
            _child(tree, args, env, log.fileno())
        deadline, code = time.monotonic() + budget, None
        while True:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                code = os.waitstatus_to_exitcode(status)
                break
            if time.monotonic() > deadline:
                break
            time.sleep(0.05)
        try:  # the child's session: what it started (a server, a worker) ends with it
            os.killpg(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        if code is None:
            os.waitpid(pid, 0)
        log.seek(0)
        return code, log.read().decode(errors="replace")


def _child(tree: Path, args: list[str], env: dict, log: int) -> None:
    code = 3
    try:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        os.setsid()
        os.dup2(log, 1)
        os.dup2(log, 2)
        os.environ.clear()
        os.environ.update(env)
        os.chdir(tree)
        sys.path.insert(0, str(tree))
        sys.dont_write_bytecode = True
        import pytest

        code = int(pytest.main(args))
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
