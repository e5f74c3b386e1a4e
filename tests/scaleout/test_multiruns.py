"""Multiruns through the parallel (joblib) and submitit launchers, and a report, over a tracking server."""
from __future__ import annotations

from pathlib import Path

import pytest
from joblib import cpu_count
from mlflow.tracking import MlflowClient

from tests.cli import User, one_line_error
from tests.services import api


def http_user(home: Path, server: str) -> User:
    class OverHttp(User):
        def env(self) -> dict[str, str]:
            return {**super().env(), "MLFLOW_TRACKING_URI": server}

    return OverHttp(home)


def test_a_parallel_multirun_and_its_report_entirely_over_http(file_server, tmp_path):
    user = http_user(tmp_path, file_server)
    experiment = "over_http"
    user.run(f"python -m cg.run -m method=baseline,clipgraphs train.epochs=4 train.progress=false train.tsne=false "
             f"hydra/launcher=parallel tracking.experiment={experiment}")
    user.run(f"python -m cg.report --experiment {experiment} --out {tmp_path / 'reports'}")

    client = MlflowClient(file_server)
    found = client.get_experiment_by_name(experiment)
    assert found.artifact_location.startswith("mlflow-artifacts:")  # artifacts go through the server
    (parent,) = [r for r in client.search_runs([found.experiment_id]) if r.data.tags["cg.role"] == "parent"]
    jobs = {r.data.params["method"]: r for r in client.search_runs([found.experiment_id])
            if r.data.tags.get("mlflow.parentRunId") == parent.info.run_id}
    assert sorted(jobs) == ["baseline", "clipgraphs"] and parent.info.status == "FINISHED"
    assert {r.info.status for r in jobs.values()} == {"FINISHED"}
    history = client.get_metric_history(jobs["clipgraphs"].info.run_id, "train_loss")
    assert [m.step for m in history] == list(range(1, 5))  # every epoch's batched write arrived
    for run in jobs.values():  # the per-object table is stored by the server, where the report read it
        listed = api(file_server, f"artifacts/list?run_id={run.info.run_id}", method="GET")
        assert "test_per_object.csv" in {f["path"] for f in listed["files"]}
    assert not (tmp_path / "mlruns").exists()

    baselines, unseen = ((tmp_path / "reports" / page).read_text() for page in ("baselines.md", "unseen.md"))
    assert f"{jobs['baseline'].data.metrics['test_mAP']:.3f}" in baselines
    assert f"{jobs['clipgraphs'].data.metrics['test_mAP']:.3f}" in unseen
    assert "hydra/launcher=parallel tracking.experiment=over_http`: parent run, 1 of its runs used here" in unseen


@pytest.mark.parametrize("launcher", ["parallel", "submitit_local"])
def test_a_failed_job_fails_the_parent_and_leaves_the_others_nested_with_their_share_of_cores(launcher, real_data,
                                                                                             tmp_path):
    """Job 0 asks for more negatives than the graph has; job 1 runs. The launcher runs them at once, each
    on cores // 2 threads; the parent ends FAILED naming job 0, the other job's run is kept under it."""
    user = User(tmp_path)
    done = user.run("python -m cg.run -m sampling=object_anchor,room_anchor sampling.k=20 train.epochs=3 "
                    f"train.progress=false train.tsne=false hydra/launcher={launcher}", expect=None)
    one_line_error(done, "job 0 (sampling=object_anchor sampling.k=20", "expected at most 16")
    (parent,) = user.runs("name like 'multirun%'")
    assert parent["status"] == "FAILED" and user.tags(parent["run_uuid"])["cg.failed_jobs"] == "0"
    (job,) = user.runs("name not like 'multirun%'")
    tags = user.tags(job["run_uuid"])
    assert job["status"] == "FINISHED" and user.params(job["run_uuid"])["sampling"] == "room_anchor"
    assert tags["mlflow.parentRunId"] == parent["run_uuid"]
    assert tags["cg.threads"] == str(max(cpu_count() // 2, 1))
