"""The ablation presets compose into the intended grids, and a real parallel multirun nests its jobs."""
from __future__ import annotations

import math
import os
import subprocess
import sys

import joblib
import pytest
from hydra.core.override_parser.overrides_parser import OverridesParser
from mlflow.tracking import MlflowClient

from tests.conftest import CONF, ROOT, compose_config

JOBS = {"loss": 5, "edges": 6, "sampling": 3, "model": 6, "k": 6, "temperature": 7, "full": 540}


def grid(params) -> list[list[str]]:
    """Each axis of a ``hydra.sweeper.params`` mapping as its list of overrides, as the basic sweeper expands it."""
    parsed = OverridesParser.create().parse_overrides([f"{key}={value}" for key, value in params.items()])
    return [[f"{o.key_or_group}={v}" for v in o.sweep_string_iterator()] for o in parsed]


def test_every_preset_is_tested():
    assert {p.stem for p in (CONF / "ablation").glob("*.yaml")} == set(JOBS)


@pytest.mark.parametrize("preset", sorted(JOBS))
def test_a_preset_composes_into_its_grid(preset, tmp_path):
    axes = grid(compose_config([f"+ablation={preset}"], tmp_path).hydra.sweeper.params)
    assert math.prod(len(axis) for axis in axes) == JOBS[preset]
    for pick in (0, -1):  # the first and the last job of the grid compose too
        compose_config([f"+ablation={preset}", *(axis[pick] for axis in axes)], tmp_path)


def test_a_parallel_multirun_nests_its_jobs_in_one_sqlite_store(real_data, tracking_uri, tmp_path):
    """Two jobs at once through the joblib launcher: both land FINISHED under the one parent run, each
    with a share of the cores."""
    command = [sys.executable, "-m", "cg.run", "-m", "+ablation=loss", "loss=clipgraphs,triplet", "hydra/launcher=parallel",
               "train.epochs=2", "train.progress=false", "train.tsne=false", f"hydra.sweep.dir={tmp_path / 'multirun'}"]
    done = subprocess.run(command, cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True,
                          text=True, timeout=240)
    assert done.returncode == 0, done.stderr[-3000:]
    client = MlflowClient(tracking_uri)
    runs = client.search_runs([client.get_experiment_by_name("clipgraphs").experiment_id])
    (parent,) = [r for r in runs if r.data.tags["cg.role"] == "parent"]
    jobs = [r for r in runs if r.data.tags["cg.role"] == "job"]
    assert sorted(r.data.params["loss"] for r in jobs) == ["clipgraphs", "triplet"]
    assert all(r.data.params["ablation"] == "loss" for r in jobs)
    assert {r.data.tags["mlflow.parentRunId"] for r in jobs} == {parent.info.run_id}
    assert {r.info.status for r in [parent, *jobs]} == {"FINISHED"}
    assert {r.data.tags["cg.commit"] for r in jobs} == {parent.data.tags["cg.commit"]}  # asked of git once
    assert {r.data.tags["cg.threads"] for r in jobs} == {str(max(joblib.cpu_count() // 2, 1))}
