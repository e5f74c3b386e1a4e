"""Mutation testing of the core modules: mutate one place, run the tests that execute it, count the kills.

``bash scripts/mutation.sh [--modules evaluate graph ...] [--sample N] [--seed S] [--list]`` (the shell
script installs coverage + pytest-cov for it, outside the project's environment, and runs this at nice 10).

* Everything runs in a copy of the checkout in a temporary folder: a crash never leaves a mutated file here.
* Which tests run for a mutant: those that executed its line, from a per-test coverage map of the whole
  suite (one coverage run per test folder, cached under ``outputs/mutation/`` by the hash of ``cg/``,
  ``conf/`` and that folder); a line run inside a fixture brings the fixture's whole test file; a default
  argument brings the tests of its function's body; a change outside every function (run at import) or on
  a line only run in a subprocess brings the module's own test folder (``tests/<module>``). Fastest first,
  the module's own folder before the rest, stopping at the first failure (``-x``); other modules' tests
  slower than ``--slow`` seconds are left out. Runs fork from a process that imported the libraries once.
* A mutant is killed when those tests fail, error or time out (limit: 30 s + 3 x their unmutated time).
* ``--sample N`` draws N mutants per module with ``random.Random(seed)`` from the sorted mutant ids.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from mutants import Mutant, mutants_of
from mutation_fork import preload, run_pytest
from mutation_times import TIMES_ENV

ROOT = Path(__file__).resolve().parents[1]
MODULES = ("evaluate", "graph", "loss", "sampling", "train", "report", "data", "sweep")
CACHE = ROOT / "outputs" / "mutation"
PASSED = re.compile(r"\b\d+ passed\b")  # pytest's summary line: at least one selected test ran
IGNORED = shutil.ignore_patterns(".git", "reports", "outputs", "mlruns", "mlflow.db*", "multirun", "__pycache__",
                                 ".pytest_cache", "*.egg-info")


def digest(root: Path, paths: list[Path]) -> str:
    h = hashlib.sha256()
    for path in sorted(paths):
        h.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes())
    return h.hexdigest()[:16]


def files(root: Path, *folders: str, pattern: str = "*.py") -> list[Path]:
    return [p for folder in folders for p in (root / folder).rglob(pattern) if "__pycache__" not in p.parts]


def test_folders(tree: Path) -> list[str]:
    """``tests/<dir>`` for each folder, then each top-level test file."""
    dirs = sorted(f"tests/{p.name}" for p in (tree / "tests").iterdir() if p.is_dir() and p.name != "__pycache__")
    return dirs + sorted(f"tests/{p.name}" for p in (tree / "tests").glob("test_*.py"))


def environment(tree: Path, extra: dict | None = None) -> dict:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tree), str(Path(__file__).parent),
                                                      os.environ.get("CG_MUTATION_TOOLS", "")]),
           "PYTHONDONTWRITEBYTECODE": "1", **(extra or {})}
    env.setdefault("CG_DATA_SOURCE", str(ROOT.parent / "shared" / "data"))
    return env


def pytest_argv(args: list[str]) -> list[str]:
    return [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-p", "mutation_times", "-o", "addopts=", *args]


def coverage_map(tree: Path, folder: str) -> dict:
    """``{"lines": {path: {line: [node ids]}}, "times": {node id: s}}`` of one test folder, cached."""
    key = digest(tree, files(tree, "cg") + files(tree, "conf", pattern="*.yaml") + [tree / "tests" / "conftest.py"]
                 + (files(tree, folder) if (tree / folder).is_dir() else [tree / folder]))
    cached = CACHE / "coverage" / f"{folder.replace('/', '_')}-{key}.json"
    if cached.is_file():
        return json.loads(cached.read_text())
    print(f"coverage of {folder} (once per change of cg/, conf/ or {folder})", flush=True)
    with tempfile.TemporaryDirectory() as scratch:
        data, times = Path(scratch) / ".coverage", Path(scratch) / "times.json"
        command = pytest_argv(["--cov=cg", "--cov-context=test", "--cov-report=", folder])
        env = environment(tree, {"COVERAGE_FILE": str(data), TIMES_ENV: str(times)})
        result = subprocess.run(command, cwd=tree, env=env, capture_output=True, text=True)
        outcome = json.loads(times.read_text()) if times.is_file() else None
        if outcome is None or (result.returncode != 0 and not outcome["failed"]):
            sys.exit(f"the unmutated tests of {folder} could not run:\n{result.stdout[-3000:]}")
        from coverage import CoverageData

        covered = CoverageData(basename=str(data))
        covered.read()
        lines = {}
        for name in covered.measured_files():
            rel = str(Path(name).resolve().relative_to(tree))
            lines[rel] = {str(n): sorted(c for c in contexts if c) for n, contexts in covered.contexts_by_lineno(name).items()}
        result = {"lines": lines, **outcome}
    cached.parent.mkdir(parents=True, exist_ok=True)
    cached.write_text(json.dumps(result))
    return result


def merged_maps(tree: Path) -> tuple[dict, dict, list[str]]:
    """(path -> line -> contexts, node id -> seconds, the node ids that fail unmutated) of the whole suite."""
    lines: dict = defaultdict(lambda: defaultdict(set))
    times: dict = {}
    broken: list[str] = []
    for folder in test_folders(tree):
        found = coverage_map(tree, folder)
        for failed in found.get("failed", []):  # it fails unmutated: it can kill nothing, so it is never selected
            print(f"warning: {failed} fails without a mutant; deselected", flush=True)
            found["times"].pop(failed, None)
            broken.append(failed)
        times.update(found["times"])
        for path, by_line in found["lines"].items():
            for line, contexts in by_line.items():
                lines[path][int(line)].update(c for c in contexts if c.rpartition("|")[0] not in broken)
    return lines, times, broken


def tests_for(mutant: Mutant, lines: dict, times: dict, slow: float) -> list[str]:
    """The node ids (or test files, or the module's folder) to run for ``mutant``, in running order; tests of
    other modules' folders slower than ``slow`` seconds are left out (the score is then a lower bound)."""
    module = Path(mutant.path).parts[1]
    if mutant.import_time:  # the test that first imported the module says nothing about who reads the value
        return [f"tests/{module}"]
    contexts = set().union(*(lines.get(mutant.path, {}).get(n, set()) for n in mutant.lines))
    chosen = set()
    for context in contexts:
        node, _, phase = context.rpartition("|")
        chosen.add(node if phase == "run" else node.split("::")[0])  # a fixture's line: its whole test file
    if not chosen:
        return [f"tests/{module}"]
    whole = {c for c in chosen if "::" not in c}
    chosen = {c for c in chosen if c.split("::")[0] not in whole} | whole
    cost = lambda t: sum(v for k, v in times.items() if k == t or k.startswith(t + "::"))
    own = lambda t: t.startswith(f"tests/{module}/")
    chosen = {t for t in chosen if own(t) or cost(t) <= slow}
    return sorted(chosen, key=lambda t: (not own(t), cost(t), t)) or [f"tests/{module}"]


def run_mutant(tree: Path, mutant: Mutant, tests: list[str], budget: float) -> tuple[str, float]:
    """("killed" | "timeout" | "survived" | "untested", seconds), with the file restored whatever happens;
    "untested": every selected test skipped (say, no data mirror), so the mutant says nothing either way."""
    target = tree / mutant.path
    original = target.read_bytes()
    started = time.monotonic()
    try:
        target.write_bytes(mutant.apply(original))
        code, output = run_pytest(tree, ["-q", "-p", "no:cacheprovider", "-o", "addopts=", "-x", *tests],
                                  environment(tree), budget)
        status = "timeout" if code is None else "killed" if code else "survived" if PASSED.search(output) else "untested"
        if code in (4, 5):  # usage error / nothing collected: the selection is broken, not the code
            sys.exit(f"pytest could not run {tests}:\n{output[-2000:]}")
    finally:
        target.write_bytes(original)
    return status, time.monotonic() - started


def chosen_mutants(tree: Path, modules: list[str], sample: int | None, seed: int) -> dict[str, list[Mutant]]:
    found = {}
    for module in modules:
        every = [m for f in sorted(files(tree, f"cg/{module}")) for m in mutants_of(tree, str(f.relative_to(tree)))]
        every.sort(key=lambda m: m.id)
        found[module] = random.Random(seed).sample(every, sample) if sample and sample < len(every) else every
    return found


def source_line(tree: Path, mutant: Mutant) -> str:
    mutated = mutant.apply((tree / mutant.path).read_bytes()).decode()
    return mutated.splitlines()[mutant.line - 1].strip()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modules", nargs="+", default=list(MODULES), choices=MODULES)
    parser.add_argument("--sample", type=int, help="mutants per module (seeded); default: every mutant")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--ids", nargs="+", help="only these mutant ids (as printed) among the chosen ones")
    parser.add_argument("--list", action="store_true", help="print the chosen mutants and stop")
    parser.add_argument("--slow", type=float, default=30.0,
                        help="leave out other modules' tests slower than this many seconds (default 30)")
    args = parser.parse_args(argv)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # so the temporary tree is removed
    with tempfile.TemporaryDirectory(prefix="cg-mutation-") as scratch:
        tree = Path(scratch) / "tree"
        shutil.copytree(ROOT, tree, ignore=IGNORED)
        chosen = chosen_mutants(tree, args.modules, args.sample, args.seed)
        if args.ids:
            chosen = {module: [m for m in found if m.id in args.ids] for module, found in chosen.items()}
        if args.list:
            for module, found in chosen.items():
                for m in found:
                    print(f"{module} {m.id} {m.path}:{m.line} {m.description}: {source_line(tree, m)}")
            return 0
        results = run_all(tree, chosen, args.slow)
        report(tree, results)
    return 0


def run_all(tree: Path, chosen: dict[str, list[Mutant]], slow: float) -> dict[str, list[tuple[Mutant, str]]]:
    lines, times, broken = merged_maps(tree)
    deselect = [arg for node in broken for arg in ("--deselect", node)]
    preload()
    results: dict[str, list[tuple[Mutant, str]]] = defaultdict(list)
    total, done = sum(map(len, chosen.values())), 0
    for module, found in chosen.items():
        for mutant in found:
            tests = tests_for(mutant, lines, times, slow)
            budget = 30 + 3 * sum(v for k, v in times.items() if any(k == t or k.startswith(t) for t in tests))
            status, seconds = run_mutant(tree, mutant, [*deselect, *tests], budget)
            results[module].append((mutant, status))
            done += 1
            print(f"[{done}/{total}] {status:8} {seconds:6.1f} s {mutant.id} {mutant.path}:{mutant.line} "
                  f"{mutant.description} ({len(tests)} test ids)", flush=True)
    return results


def report(tree: Path, results: dict[str, list[tuple[Mutant, str]]]) -> None:
    print("\nmodule      killed / total")
    killed_all = total_all = 0
    for module, found in results.items():
        tested = [status for _, status in found if status != "untested"]
        killed = sum(status != "survived" for status in tested)
        killed_all, total_all = killed_all + killed, total_all + len(tested)
        print(f"{module:10} {killed:5} / {len(tested):<5} {100 * killed / max(1, len(tested)):5.1f} %")
    print(f"{'all':10} {killed_all:5} / {total_all:<5} {100 * killed_all / max(1, total_all):5.1f} %")
    for label, wanted in (("survivors", "survived"), ("untested (every selected test skipped)", "untested")):
        chosen = [m for found in results.values() for m, status in found if status == wanted]
        print(f"\n{label} ({len(chosen)}):")
        for m in chosen:
            print(f"  {m.id} {m.path}:{m.line} {m.description}: {source_line(tree, m)}")


if __name__ == "__main__":
    sys.exit(main())
