"""benchmarks/grid_job.py as a user runs it: a one-job slice of the full grid, timed by phase."""
from __future__ import annotations

import os
import subprocess
import sys

from tests.conftest import ROOT


def test_a_slice_prints_each_phase_per_job(real_data, tmp_path) -> None:
    command = [sys.executable, str(ROOT / "benchmarks" / "grid_job.py"), "loss=clipgraphs", "edges=paper",
               "sampling=room_anchor", "model=mlp,gcn", "train.epochs=3"]
    env = {k: v for k, v in os.environ.items() if k != "MLFLOW_TRACKING_URI"}  # the script's own scratch store
    done = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=600,
                          env={**env, "PYTHONPATH": str(ROOT)})
    assert done.returncode == 0, done.stderr[-3000:]
    lines = done.stdout.splitlines()
    lines = lines[next(i for i, line in enumerate(lines) if " jobs in " in line):]  # after Hydra's own log lines
    assert lines[0].startswith("2 jobs in ") and lines[1] == "s/job     phase"
    phases = {line[10:].strip().rsplit(" (", 1)[0]: float(line[:8]) for line in lines[2:]}
    assert phases["task: cg.run.run"] > phases["fit"] > phases["training steps"] > 0
    assert phases["graph"] > 0  # wrapped where the pipeline looks it up
    assert phases["compose the job's config (Hydra; the sweeper's check and the launcher's)"] > 0
    assert "(3 calls)" in next(line for line in lines if "training steps" in line)  # 3 epochs per job
