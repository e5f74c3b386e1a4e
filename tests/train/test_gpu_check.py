"""benchmarks/gpu_check.py as it is run where a GPU is lent, here with ``--device cpu``: the same code path
(the graph moved with ``KnowledgeGraph.to``, batches moved in the training step), a tiny graph and a tiny
random-init open_clip model. That the move reaches every tensor on a real GPU is what the script's own
``max_rel_diff_vs_cpu`` reports there; here the device is the CPU, so the output must be equal exactly."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
import torch

from tests.cli import tiny_clip_dir
from tests.conftest import ROOT

SCRIPT = ROOT / "benchmarks" / "gpu_check.py"


def _run(args: list[str], cwd) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "MLFLOW_TRACKING_URI"}
    return subprocess.run([sys.executable, str(SCRIPT), *args], cwd=cwd, capture_output=True, text=True,
                          timeout=300, env={**env, "PYTHONPATH": str(ROOT)})


def test_every_measurement_is_recorded_and_a_failed_one_does_not_stop_the_others(tmp_path) -> None:
    model = f"local-dir:{tiny_clip_dir(tmp_path / 'tiny-clip')}"
    out = tmp_path / "gpu.json"
    done = _run(["--device", "cpu", "--smoke", "--scale", "1", "3", "--models", "no-such-model", model,
                 "--image-size", "32", "--json", str(out)], tmp_path)
    assert done.returncode == 1, done.stderr[-3000:]  # one measurement failed: said by the exit code
    record = json.loads(out.read_text())
    assert record["device"]["device"] == "cpu"
    small, large = record["epochs"]
    assert (small["scale"], large["scale"]) == (1, 3) and large["nodes"] > small["nodes"]
    for scale in (small, large):
        assert "error" not in scale, scale
        assert scale["max_rel_diff_vs_cpu"] == 0.0  # the CPU against itself: the same products
        assert scale["harness_fp32_s"] > 0 and scale["harness_bf16_s"] > 0
    failed, tiny = record["images"]
    assert failed["model"] == "no-such-model" and "no-such-model" in failed["error"] and "images_per_s" not in failed
    assert tiny["model"] == model and "error" not in tiny, tiny
    assert tiny["images_per_s"] > 0 and tiny["image_size"] == [32, 32] and tiny["precision"] == "fp32"
    assert f"images, {model}: " in done.stdout and "images, no-such-model: " in done.stdout


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has a CUDA device")
def test_without_a_gpu_the_default_device_is_refused_in_one_line(tmp_path) -> None:
    done = _run(["--smoke"], tmp_path)
    assert done.returncode == 2 and not (tmp_path / "gpu.json").exists()
    assert done.stderr.strip().splitlines() == ["error: --device cuda: torch sees no CUDA device here "
                                                "(use --device cpu to try the code)"]
