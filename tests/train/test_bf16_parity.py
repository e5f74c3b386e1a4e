"""benchmarks/bf16_parity.py as a user runs it: both precisions per seed, their means, the goal's verdict."""
from __future__ import annotations

import os
import subprocess
import sys

from tests.conftest import ROOT


def test_it_prints_each_seed_the_means_and_whether_the_gap_meets_the_goal(real_data, tmp_path) -> None:
    command = [sys.executable, str(ROOT / "benchmarks" / "bf16_parity.py"), "--seeds", "0,1", "train.epochs=5"]
    env = {k: v for k, v in os.environ.items() if k != "MLFLOW_TRACKING_URI"}  # the script's own scratch store
    done = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=600,
                          env={**env, "PYTHONPATH": str(ROOT)})
    assert done.returncode == 0, done.stderr[-3000:]
    header, *seeds, mean = done.stdout.splitlines()
    assert header.startswith("seed") and [row.split()[0] for row in seeds] == ["0", "1"]
    values = [[float(v.strip("()")) for v in row.split()[1:6]] for row in seeds]  # mAP, epoch, mAP, epoch, gap
    assert all(abs(m16 - m32 - gap) < 1e-4 and e32 <= 5 and e16 <= 5 for m32, e32, m16, e16, gap in values)
    fp32, bf16, gap = (float(v) for v in mean.split()[1:4])
    assert abs(fp32 - sum(v[0] for v in values) / 2) < 1e-4 and abs(bf16 - fp32 - gap) < 1e-4
    assert mean.endswith("met)") == (abs(gap) <= 0.005) and ("NOT met" in mean) == (abs(gap) > 0.005)
