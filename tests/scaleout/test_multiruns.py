"""Multiruns through the parallel (joblib) and submitit launchers, and a report, over a tracking server."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
from joblib import cpu_count
from mlflow.tracking import MlflowClient

from cg.report.confusions import summed
from cg.report.per_object import mean_ap
from cg.report.runs import load_runs
from tests.cli import ROOT, User
from tests.report.pages_store import log_confusion, log_run
from tests.services import api


def test_runs_written_to_the_file_are_served(file_store, file_server, tmp_path):
    """A multirun written straight to the sqlite file (artifacts beside it) is listed through the server."""
    user = User(tmp_path)
    user.run(f"python -m cg.run -m method=baseline encoder=vit,gpt3 tracking.experiment=to_the_file "
             f"hydra.sweep.dir={tmp_path / 'multirun'}", env={"MLFLOW_TRACKING_URI": file_store})
    experiment = api(file_server, "experiments/get-by-name?experiment_name=to_the_file", method="GET")["experiment"]
    runs = api(file_server, "runs/search", {"experiment_ids": [experiment["experiment_id"]]})["runs"]
    tags = {r["info"]["run_id"]: {t["key"]: t["value"] for t in r["data"]["tags"]} for r in runs}
    (parent,) = [run for run, tag in tags.items() if tag["cg.role"] == "parent"]
    jobs = [r for r in runs if tags[r["info"]["run_id"]]["cg.role"] == "job"]
    assert len(jobs) == 2
    for job in jobs:
        assert tags[job["info"]["run_id"]]["mlflow.parentRunId"] == parent and job["info"]["status"] == "FINISHED"
        params = {p["key"]: p["value"] for p in job["data"]["params"]}
        metrics = {m["key"]: m["value"] for m in job["data"]["metrics"]}
        assert params["method"] == "baseline" and params["encoder"] in {"vit", "gpt3"}
        assert 0 < metrics["test_mAP"] <= 1 and metrics["test_n_objects"] in {269, 110}
        listed = api(file_server, f"artifacts/list?run_id={job['info']['run_id']}", method="GET")
        assert "test_per_object.csv" in {f["path"] for f in listed["files"]}


def test_a_parallel_ablation_then_the_report_entirely_over_http(file_server, tmp_path):
    """The README's commands (with 10 epochs) and ``MLFLOW_TRACKING_URI`` set to the server (this test alone
    writes its default experiment): every run, metric and artifact goes through the server, where the report
    reads them."""
    user, http = User(tmp_path), {"MLFLOW_TRACKING_URI": file_server}
    user.run("python -m cg.run -m +ablation=sampling hydra/launcher=parallel train.epochs=10", env=http)
    user.run("python -m cg.report", env=http)

    client = MlflowClient(file_server)
    experiment = client.get_experiment_by_name("clipgraphs")
    assert experiment.artifact_location.startswith("mlflow-artifacts:")  # stored by the server, not here
    runs = client.search_runs([experiment.experiment_id])
    (parent,) = [r for r in runs if r.data.tags["cg.role"] == "parent"]
    jobs = {r.data.params["sampling"]: r for r in runs if r.data.tags.get("mlflow.parentRunId") == parent.info.run_id}
    assert sorted(jobs) == ["hard_negative", "object_anchor", "room_anchor"] and len(runs) == 4
    assert {r.info.status for r in [parent, *jobs.values()]} == {"FINISHED"}
    for job in jobs.values():
        steps = [m.step for m in client.get_metric_history(job.info.run_id, "train_loss")]
        assert sorted(steps) == list(range(1, int(job.data.metrics["epochs_run"]) + 1))  # every batch arrived
        listed = api(file_server, f"artifacts/list?run_id={job.info.run_id}", method="GET")
        assert "test_per_object.csv" in {f["path"] for f in listed["files"]}
    assert not (tmp_path / "mlruns").exists()

    # 10 epochs are another configuration than the paper's 300: read over HTTP, named, kept out of the table
    sampling = (user.outputs / "reports" / "ablations.md").read_text().split("## Sampling")[1].split("## ")[0]
    assert "_No runs at the paper setting._" in sampling
    assert "3 runs with the paper's other choices ran another configuration and are left out" in sampling
    assert "`train.epochs=10` (recipe: 300)" in sampling


def test_the_report_reads_each_runs_artifacts_where_the_server_keeps_them(file_server):
    """Per-object APs and confusion counts come from each run's ``artifact_uri`` (``mlflow-artifacts:``, the
    server's), the runs' own files and no other run's."""
    client = MlflowClient(file_server)
    exp = client.create_experiment("artifacts_over_http")
    first = log_run(client, exp, {"seed": "0"}, {}, (["cup", "fork"], [1.0, 0.5]))
    second = log_run(client, exp, {"seed": "1"}, {}, (["cup", "fork"], [0.5, 0.25]))
    log_confusion(client, first, [[1, 0], [2, 3]], ["kitchen", "bathroom"])
    log_confusion(client, second, [[4, 1], [0, 5]], ["kitchen", "bathroom"])
    runs = load_runs(file_server, "artifacts_over_http")
    assert runs["artifact_uri"].str.startswith("mlflow-artifacts:").all()
    ap, n = mean_ap(runs)
    assert n == 2 and ap.to_dict() == {"cup": 0.75, "fork": 0.375}
    assert mean_ap(runs[runs["run_id"] == second])[0].to_dict() == {"cup": 0.5, "fork": 0.25}
    total, n = summed(runs)
    assert n == 2 and total.to_numpy().tolist() == [[5, 1], [2, 8]]


@pytest.mark.parametrize("launcher", ["parallel", "submitit_local"])
def test_failed_and_killed_jobs_fail_the_parent_naming_them_and_the_others_keep_their_runs(launcher, real_data,
                                                                                         tmp_path):
    """Jobs 0 and 2 ask for more negatives than the graph has; job 1 trains 3 epochs; job 3 trains until its
    process is SIGKILLed (as the OOM killer would) after job 1 has finished. Each job runs on its share of
    the cores and nests under the parent, which ends FAILED naming jobs 0, 2 and 3."""
    user = User(tmp_path)
    argv = [sys.executable, "-m", "cg.run", "-m", "train.epochs=3,100000000", "sampling=object_anchor,room_anchor",
            "sampling.k=20", "train.patience=100000000", "train.progress=false", "train.tsne=false",
            f"hydra/launcher={launcher}"]
    multirun = subprocess.Popen(argv, cwd=ROOT, env=user.env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                text=True)
    deadline = time.monotonic() + 600
    while not (_job(user, 1, "FINISHED") and _job(user, 3, "RUNNING")):
        assert multirun.poll() is None and time.monotonic() < deadline, multirun.stderr.read()[-3000:]
        time.sleep(0.5)
    victim = _job(user, 3, "RUNNING")
    os.kill(int(user.tags(victim["run_uuid"])["cg.process"].split()[2]), signal.SIGKILL)
    _, stderr = multirun.communicate(timeout=300)

    assert multirun.returncode != 0  # the launcher's own error (a worker or job that died) ends the command
    for number in (0, 2):  # each said why, in one line, on the command's stderr
        (line,) = [line for line in stderr.splitlines() if line.startswith(f"error: job {number} (")]
        assert "sampling=object_anchor" in line and "sampling.k=20: expected at most 16" in line
    (parent,) = user.runs("name like 'multirun%'")
    assert parent["status"] == "FAILED" and user.tags(parent["run_uuid"])["cg.failed_jobs"] == "0,2,3"
    kept, (killed,) = _job(user, 1, "FINISHED"), user.runs(f"run_uuid = '{victim['run_uuid']}'")
    assert user.params(kept["run_uuid"])["sampling"] == "room_anchor"
    assert killed["status"] == "FAILED" and user.tags(killed["run_uuid"])["cg.failure"].startswith("process ")
    for run in (kept, killed):
        tags = user.tags(run["run_uuid"])
        assert tags["mlflow.parentRunId"] == parent["run_uuid"]
        # joblib's 2 workers, or submitit's 4 jobs at once, share the cores
        assert tags["cg.threads"] == str(max(cpu_count() // (2 if launcher == "parallel" else 4), 1))


def _job(user: User, number: int, status: str) -> dict | None:
    """The run of multirun job ``number`` if it has ``status``."""
    for run in user.runs(f"status = '{status}' and name not like 'multirun%'"):
        if user.tags(run["run_uuid"]).get("cg.job") == str(number):
            return run
    return None
