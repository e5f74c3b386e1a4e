"""A real multirun from the command line, read back through the REST API of ``mlflow server`` on loopback."""
import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request

import pytest

from tests.conftest import ROOT


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def api(port: int, endpoint: str, body: dict | None = None, method: str = "POST") -> dict:
    url = f"http://127.0.0.1:{port}/api/2.0/mlflow/{endpoint}"
    data = json.dumps(body).encode() if body is not None else None
    request = urllib.request.Request(url, data=data, method=method, headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(request, timeout=10) as response:
        return json.load(response)


@pytest.fixture
def server(tmp_path):
    """Yields a function that starts ``mlflow server`` over a store and returns its port."""
    procs = []

    def start(store: str) -> int:
        port = free_port()
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "mlflow", "server", "--backend-store-uri", store, "--host", "127.0.0.1",
             "--port", str(port), "--workers", "1", "--default-artifact-root", str(tmp_path / "mlruns")],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tmp_path, start_new_session=True))
        deadline = time.time() + 180  # a busy 2-core machine has taken over a minute to bring uvicorn up
        while time.time() < deadline:
            try:
                urllib.request.urlopen(f"http://127.0.0.1:{port}/health", timeout=2)
                return port
            except OSError:
                time.sleep(0.5)
        raise TimeoutError("mlflow server did not start in 180 s")

    yield start
    for proc in procs:  # the server and its uvicorn worker: the whole process group, forcibly if it lingers
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=30)


@pytest.mark.slow
def test_multirun_is_listed_by_the_server(real_data, tmp_path, server):
    store = f"sqlite:///{tmp_path / 'mlflow.db'}"
    env = {**os.environ, "MLFLOW_TRACKING_URI": store, "PYTHONPATH": str(ROOT)}
    subprocess.run(
        [sys.executable, "-m", "cg.run", "-m", "method=baseline", "encoder=vit,gpt3", f"hydra.sweep.dir={tmp_path / 'multirun'}"],
        cwd=tmp_path, env=env, check=True, capture_output=True, timeout=300)
    port = server(store)
    experiment = api(port, "experiments/get-by-name?experiment_name=clipgraphs", method="GET")["experiment"]
    runs = api(port, "runs/search", {"experiment_ids": [experiment["experiment_id"]], "max_results": 50})["runs"]
    tags = [{t["key"]: t["value"] for t in r["data"].get("tags", [])} for r in runs]
    parents = [r for r, t in zip(runs, tags) if t.get("cg.role") == "parent"]
    jobs = [(r, t) for r, t in zip(runs, tags) if t.get("cg.role") == "job"]
    assert len(parents) == 1 and len(jobs) == 2
    parent_id = parents[0]["info"]["run_id"]
    for job, tag in jobs:
        assert tag["mlflow.parentRunId"] == parent_id
        assert job["info"]["status"] == "FINISHED"
        params = {p["key"]: p["value"] for p in job["data"]["params"]}
        metrics = {m["key"]: m["value"] for m in job["data"]["metrics"]}
        assert params["method"] == "baseline" and params["encoder"] in {"vit", "gpt3"}
        assert 0 < metrics["test_mAP"] <= 1 and metrics["test_n_objects"] in {269, 110}
        listed = api(port, f"artifacts/list?run_id={job['info']['run_id']}", method="GET")
        assert "test_per_object.csv" in {f["path"] for f in listed.get("files", [])}
