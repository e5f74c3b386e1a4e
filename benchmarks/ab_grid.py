"""Two versions of the harness timed side by side on one slice of ``+ablation=full``, and their results compared.

Back-to-back timings on a shared 2-core host drift by up to 30 % within the hour, which hides the 5-10 % a
speed change is usually worth. Here both sides run at once, under the same conditions: each is one
``python -m cg.run -m +ablation=full`` (Hydra's basic launcher, one torch thread) pinned to a core of its own,
with its own scratch store. A side is a git ref (checked out into a temporary worktree, removed after) or,
by default for ``--b``, this checkout as it is; either can add overrides (``--b-override
train.precision=bf16`` compares two settings of one version). It prints both sides' wall and CPU seconds
and b's wall time over a's, then ``benchmarks/same_metrics.py``'s comparison of the two stores, job by job.
The side that finishes first leaves the other the machine to itself for the rest: the slower side's time
is a little flattering, so the ratio understates a difference, never invents one.

Every job run records the commit of the code it ran (``cg.commit``, ``cg.tracking.mlflow_run.git_commit``): a
side whose jobs name another commit than the one its checkout holds ran the wrong code, and fails the
comparison. Run it in the project's environment (``source scripts/env.sh``), as the other benchmarks.
Exits 1 when a side fails, ran the wrong code, or any job's results differ.

    python benchmarks/ab_grid.py --a HEAD~1                          # HEAD~1 against this checkout, 18 jobs
    python benchmarks/ab_grid.py --a main --b HEAD loss=triplet edges=paper,binary
    python benchmarks/ab_grid.py --a HEAD --b-override train.precision=bf16 --json ab.json
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import NoReturn

from cg.tracking.callbacks import COMMIT_ENV, PARENT_RUN_ENV
from cg.tracking.mlflow_run import git_commit

ROOT = Path(__file__).resolve().parents[1]
SAME_METRICS = ROOT / "benchmarks" / "same_metrics.py"
# what the tool's own environment must not pass on: each side's code, store and parent run are its own
SIDE_UNSET = ("PYTHONPATH", "MLFLOW_TRACKING_URI", COMMIT_ENV, PARENT_RUN_ENV)


@dataclass
class Side:
    name: str
    ref: str | None  # None: this checkout as it is
    overrides: list[str] = field(default_factory=list)
    checkout: Path = ROOT
    commit: str = ""

    def describe(self) -> str:
        extra = f" + {' '.join(self.overrides)}" if self.overrides else ""
        return f"{self.name}: {self.ref or 'this checkout'} ({self.commit}){extra}"


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("overrides", nargs="*", default=["loss=clipgraphs", "edges=paper"],
                        help="Hydra overrides narrowing the grid, for both sides (default: loss=clipgraphs edges=paper)")
    parser.add_argument("--a", default="HEAD", metavar="REF", help="side a: a git ref (default: HEAD)")
    parser.add_argument("--b", default=None, metavar="REF", help="side b: a git ref (default: this checkout as it is)")
    parser.add_argument("--a-override", action="append", default=[], metavar="KEY=VALUE", help="side a's own override")
    parser.add_argument("--b-override", action="append", default=[], metavar="KEY=VALUE", help="side b's own override")
    parser.add_argument("--json", type=Path, default=None, metavar="PATH", help="also write the figures here")
    return parser.parse_args(argv)


def two_cores() -> tuple[int, int]:
    cores = sorted(os.sched_getaffinity(0))
    if len(cores) < 2:
        refuse(f"needs 2 cores to run the sides side by side; this process may use {len(cores)}")
    return cores[0], cores[1]


def refuse(message: str) -> NoReturn:
    """Bad input: one line on stderr, exit code 2."""
    print(f"ab_grid: {message}", file=sys.stderr)
    raise SystemExit(2)


def git(*args: str, cwd: Path = ROOT) -> str:
    return subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, check=True).stdout.strip()


@contextmanager
def checked_out(sides: Sequence[Side], tmp: Path) -> Iterator[None]:
    """Each side with a ref in a detached worktree of its own under ``tmp``, removed on the way out."""
    made = []
    try:
        for side in sides:
            if side.ref is not None:
                side.checkout = tmp / f"checkout-{side.name}"
                try:
                    git("worktree", "add", "--detach", "--quiet", str(side.checkout), side.ref)
                except subprocess.CalledProcessError as error:
                    lines = error.stderr.strip().splitlines() or ["git worktree add failed"]
                    refuse(f"--{side.name} {side.ref}: not a commit of {ROOT} ({lines[-1]})")
                made.append(side.checkout)
            side.commit = git_commit(side.checkout)  # what the side's jobs record as cg.commit
        yield
    finally:
        for path in made:
            git("worktree", "remove", "--force", str(path))


def start(side: Side, core: int, overrides: Sequence[str], out: Path, store: str) -> subprocess.Popen:
    out.mkdir(parents=True)
    env = {k: v for k, v in os.environ.items() if k not in SIDE_UNSET}
    env.update(PYTHONPATH=str(side.checkout), MLFLOW_TRACKING_URI=store, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    command = [sys.executable, "-m", "cg.run", "-m", "+ablation=full", "train.progress=false",
               f"hydra.sweep.dir={out / 'sweep'}", *overrides, *side.overrides]
    with (out / "log.txt").open("w") as log:  # the child writes to its own copy of the descriptor
        # cwd: a new sqlite store puts its artifacts in ./mlruns
        return subprocess.Popen(command, cwd=out, env=env, stdout=log, stderr=subprocess.STDOUT,
                                preexec_fn=lambda: os.sched_setaffinity(0, {core}))


def wait_all(processes: Sequence[subprocess.Popen], started: float) -> list[dict]:
    """Wall and CPU seconds (its own and its children's) and the exit status of each process, each taken when
    that process ends, whichever ends first."""
    ours, figures = {process.pid for process in processes}, {}
    while len(figures) < len(processes):
        pid, status, usage = os.wait4(-1, 0)
        if pid not in ours:
            continue
        figures[pid] = {"wall_s": round(time.perf_counter() - started, 2),
                        "cpu_s": round(usage.ru_utime + usage.ru_stime, 2),
                        "returncode": os.waitstatus_to_exitcode(status)}
    for process in processes:
        process.returncode = figures[process.pid]["returncode"]
    return [figures[process.pid] for process in processes]


def job_commits(uri: str) -> tuple[int, set[str]]:
    """How many job runs the store ``uri`` holds and the commits they record."""
    from mlflow.tracking import MlflowClient

    client = MlflowClient(uri)
    runs = [run for experiment in client.search_experiments()
            for run in client.search_runs([experiment.experiment_id], "tags.`cg.role` = 'job'", max_results=50_000)]
    return len(runs), {run.data.tags.get("cg.commit", "") for run in runs}


def problem(side: Side, returncode: int, commits: set[str], log: Path) -> str:
    """Why a side's figures say nothing of its code (it failed, or its jobs ran another commit), or ''."""
    if returncode:
        return f"FAILED (exit {returncode}): see {log}"
    if not commits:
        return f"no job runs in its store: see {log}"
    if commits != {side.commit}:
        return f"WRONG CODE: its jobs ran {sorted(commits)}, not {side.commit}"
    return ""


def run_side_by_side(sides: Sequence[Side], cores: Sequence[int], overrides: Sequence[str], out: Path) -> dict:
    stores = {side.name: f"sqlite:///{out / side.name / 'mlflow.db'}" for side in sides}
    started = time.perf_counter()
    processes = [start(side, core, overrides, out / side.name, stores[side.name]) for side, core in zip(sides, cores)]
    cpus = [sorted(os.sched_getaffinity(process.pid)) for process in processes]  # what each side may run on
    ended = wait_all(processes, started)
    figures = {side.name: {"cpus": allowed, **times} for side, allowed, times in zip(sides, cpus, ended)}
    for side in sides:
        entry, log = figures[side.name], out / side.name / "log.txt"
        entry["jobs"], commits = job_commits(stores[side.name]) if entry["returncode"] == 0 else (0, set())
        entry["problem"] = problem(side, entry["returncode"], commits, log)
        print(f"  {side.name}  cores {entry['cpus']}: {entry['wall_s']:8.1f} s wall, {entry['cpu_s']:8.1f} s CPU, "
              f"{entry['jobs']} jobs{', ' + entry['problem'] if entry['problem'] else ''}")
    a, b = (figures[side.name] for side in sides)
    figures["b_over_a"] = round(b["wall_s"] / a["wall_s"], 3)
    compared = subprocess.run([sys.executable, str(SAME_METRICS), *stores.values()], capture_output=True, text=True)
    figures["same_metrics"] = compared.stdout.strip().splitlines()
    figures["identical"] = compared.returncode == 0
    print(f"  b/a wall {figures['b_over_a']:.3f}; same_metrics:")
    for line in figures["same_metrics"] or ["(no output)"]:
        print(f"    {line}")
    return figures


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    cores = two_cores()
    sides = [Side("a", args.a, args.a_override), Side("b", args.b, args.b_override)]
    with tempfile.TemporaryDirectory(prefix="cg-ab-grid-") as tmp, checked_out(sides, Path(tmp)):
        for side in sides:
            print(side.describe())
        print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
        figures = run_side_by_side(sides, cores, args.overrides, Path(tmp))
    ok = not any(figures[side.name]["problem"] for side in sides) and figures["identical"]
    print("results identical" if ok else "NOT the same: see above")
    if args.json:
        args.json.write_text(json.dumps({"sides": [vars(s) | {"checkout": str(s.checkout)} for s in sides],
                                         "overrides": args.overrides, **figures, "ok": ok}, indent=2))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
