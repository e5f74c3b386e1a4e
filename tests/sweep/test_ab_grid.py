"""benchmarks/ab_grid.py: two versions of the harness on one grid slice at once, each on its own core and store."""
from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys

import pytest

from tests.conftest import ROOT

SCRIPT = ROOT / "benchmarks" / "ab_grid.py"
SLICE = ["loss=clipgraphs", "edges=paper", "sampling=room_anchor", "model=mlp", "train.epochs=2"]

pytestmark = pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2 or not (ROOT / ".git").exists(),
                                reason="needs 2 cores and a git checkout")


ENV = {**os.environ, "PYTHONPATH": str(ROOT)}  # as after `source scripts/env.sh`


def _ab(tmp_path, *args: str) -> tuple[subprocess.CompletedProcess, dict]:
    done = subprocess.run([sys.executable, str(SCRIPT), "--a", "HEAD", "--b", "HEAD", "--json",
                           str(tmp_path / "ab.json"), *args, *SLICE], cwd=tmp_path, capture_output=True, text=True,
                          timeout=600, env=ENV)
    return done, json.loads((tmp_path / "ab.json").read_text())


def _worktrees() -> str:
    return subprocess.run(["git", "worktree", "list"], cwd=ROOT, capture_output=True, text=True, check=True).stdout


def test_one_version_against_itself_times_both_sides_on_their_own_cores_and_agrees(real_data, tmp_path) -> None:
    before = _worktrees()
    done, record = _ab(tmp_path)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    assert [side["commit"] for side in record["sides"]] == [commit, commit]
    first, second = sorted(os.sched_getaffinity(0))[:2]
    assert sorted([record["a"]["cpus"], record["b"]["cpus"]]) == [[first], [second]]  # a core each
    for name in "ab":
        side = record[name]
        assert side["returncode"] == 0 and side["jobs"] == 1 and side["problem"] == ""
        # one core each: no more CPU than wall; at least the ~5 s that torch, MLflow and Hydra take to import
        assert 3 < side["cpu_s"] <= side["wall_s"] * 1.05
    assert record["b_over_a"] == round(record["b"]["wall_s"] / record["a"]["wall_s"], 3)
    assert record["identical"] and "1 identical, 0 differ" in record["same_metrics"][-1]
    assert done.stdout.splitlines()[-1] == "results identical"
    assert _worktrees() == before  # the temporary checkouts are gone


def test_a_setting_that_moves_results_fails_the_comparison(real_data, tmp_path) -> None:
    done, record = _ab(tmp_path, "--b-override", "train.precision=bf16")
    assert done.returncode == 1
    assert record["a"]["problem"] == record["b"]["problem"] == ""  # the right code, other results
    assert not record["identical"] and "0 identical, 1 differ" in "\n".join(record["same_metrics"])
    assert "differs: " in done.stdout and done.stdout.splitlines()[-1] == "NOT the same: see above"


def test_a_ref_that_names_no_commit_is_one_line_and_leaves_no_worktree(tmp_path) -> None:
    before = _worktrees()
    done = subprocess.run([sys.executable, str(SCRIPT), "--a", "HEAD", "--b", "no-such-ref", *SLICE], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120, env=ENV)
    assert done.returncode == 2 and done.stdout == ""
    assert len(done.stderr.splitlines()) == 1 and done.stderr.startswith("ab_grid: --b no-such-ref: not a commit of ")
    assert _worktrees() == before  # side a's worktree, made first, is removed too


def test_a_side_that_failed_ran_no_job_or_ran_other_code_is_named(monkeypatch) -> None:
    spec = importlib.util.spec_from_file_location("ab_grid", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "ab_grid", module)  # dataclasses look their module up while it executes
    spec.loader.exec_module(module)
    side, log = module.Side("a", "HEAD", commit="c0ffee"), ROOT / "log.txt"
    assert module.problem(side, 0, {"c0ffee"}, log) == ""
    assert module.problem(side, 2, {"c0ffee"}, log) == f"FAILED (exit 2): see {log}"
    assert module.problem(side, 0, set(), log) == f"no job runs in its store: see {log}"
    assert module.problem(side, 0, {"beef"}, log) == "WRONG CODE: its jobs ran ['beef'], not c0ffee"
    assert module.problem(side, 0, {"beef", "c0ffee"}, log).startswith("WRONG CODE: its jobs ran ['beef', 'c0ffee']")
