"""Wall times of the scale-out paths on this machine, measured in one run and printed with their ratios:

- the full grid (``python -m cg.run -m +ablation=full hydra/launcher=parallel train.progress=false``, 540
  jobs) writing to a sqlite file vs to a tracking server (``scripts/tracking_server.sh`` over PostgreSQL);
- a 20-trial sweep (``sweeps/temperature_k.yaml``) run by 2 workers at once, each on its share of the
  cores, on the default sqlite study (both in one folder) vs a PostgreSQL study (each in its own folder, as
  on two machines).

Each measurement starts from an empty store and study; the data is fetched once before any is timed.

    python benchmarks/scaleout.py                 # what the README reports (about 40 minutes here)
    python benchmarks/scaleout.py --grid "method=baseline encoder=vit,gpt3" --trials 2 train.epochs=3   # a smoke run

Needs Debian's PostgreSQL server programs (``apt-get install -y postgresql``); run it from the checkout
(``source scripts/env.sh``) with ``CG_DATA_SOURCE`` set as for the tests if there is no internet.
"""
from __future__ import annotations

import argparse
import os
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the test suite's service helpers: the same PostgreSQL and server start

from hydra_plugins.cg_launchers import THREAD_VARIABLES, threads_per_job  # noqa: E402
from tests.services import postgres, tracking_server  # noqa: E402

GRID = "+ablation=full hydra/launcher=parallel train.progress=false"


def timed(commands: list[list[str]], env: dict[str, str]) -> float:
    """Seconds until every command (started together) has finished; any failure stops the benchmark."""
    started = time.perf_counter()
    running = [subprocess.Popen(argv, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
               for argv in commands]
    for process, argv in zip(running, commands):
        _, err = process.communicate()
        if process.returncode:
            raise SystemExit(f"{shlex.join(argv)} failed ({process.returncode}):\n{err[-3000:]}")
    return time.perf_counter() - started


def grid(home: Path, env: dict[str, str], uri: str, overrides: str) -> float:
    return timed([[sys.executable, "-m", "cg.run", "-m", *shlex.split(overrides)]],
                 {**env, "MLFLOW_TRACKING_URI": uri, "CG_OUTPUT_DIR": str(home / "outputs")})


def sweep(home: Path, env: dict[str, str], trials: int, overrides: list[str], storage: str | None) -> float:
    """Two workers on one study: sharing one folder's sqlite study, or each its own folder and ``storage``."""
    def worker(i: int) -> list[str]:
        where = ["--dir", str(home / f"study{i}"), "--storage", storage] if storage else ["--dir", str(home / "study")]
        return [sys.executable, "-m", "cg.sweep", "sweeps/temperature_k.yaml", "--n-trials", str(trials), *where,
                *overrides]

    # each worker on its share of the cores, as the launchers cap their jobs: two workers on all the cores
    # spend most of their time waiting on each other's threads
    share = {name: str(threads_per_job(2, None)) for name in THREAD_VARIABLES}
    return timed([worker(0), worker(1)], {**env, **share, "MLFLOW_TRACKING_URI": f"sqlite:///{home / 'mlflow.db'}",
                                          "CG_OUTPUT_DIR": str(home / "outputs")})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", default=GRID, help=f"the multirun's arguments (default: {GRID!r})")
    parser.add_argument("--trials", type=int, default=20, help="the sweep's --n-trials (default: 20)")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides for every sweep trial")
    args = parser.parse_args()
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="cg-scaleout-") as scratch, postgres() as pg:
        root = Path(scratch)
        env = {**os.environ, "PYTHONPATH": str(ROOT), "CG_DATA_DIR": str(root / "data")}
        subprocess.run([sys.executable, "-m", "cg.data", "fetch"], cwd=ROOT, env=env, check=True, capture_output=True)
        times = {"grid, sqlite file": grid(root / "grid-file", env, f"sqlite:///{root / 'grid-file' / 'mlflow.db'}",
                                           args.grid)}
        started = time.perf_counter()
        with tracking_server(pg.create_database("mlflow"), root / "artifacts", root / "server.log") as url:
            print(f"tracking server up in {time.perf_counter() - started:.0f} s (not counted)", flush=True)
            times["grid, tracking server"] = grid(root / "grid-server", env, url, args.grid)
        times["sweep, sqlite"] = sweep(root / "sweep-file", env, args.trials, args.overrides, None)
        times["sweep, postgresql"] = sweep(root / "sweep-pg", env, args.trials, args.overrides,
                                           pg.create_database("optuna"))
    print(f"grid `{args.grid}`; sweep of {args.trials} trials by 2 workers; "
          f"1-minute load average {load:.1f} at the start, {os.getloadavg()[0]:.1f} at the end")
    for name, seconds in times.items():
        print(f"{name:24s} {seconds:8.1f} s")
    print(f"tracking server / sqlite file (grid): {times['grid, tracking server'] / times['grid, sqlite file']:.2f}")
    print(f"postgresql / sqlite (sweep):          {times['sweep, postgresql'] / times['sweep, sqlite']:.2f}")


if __name__ == "__main__":
    main()
