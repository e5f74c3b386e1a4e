"""Runs land in a real MLflow store with params, metrics and artifacts; a failure marks the run FAILED."""
import mlflow
import pytest
from mlflow.tracking import MlflowClient

from cg.run import run
from cg.tracking import tracked_run
from tests.conftest import compose_config


def test_baseline_run_logs_params_metrics_artifacts(real_data, tracking_uri, tmp_path):
    cfg = compose_config(["method=baseline", "encoder=vit"], tmp_path)
    mAP = run(cfg)
    client = MlflowClient(tracking_uri)
    (found,) = mlflow.search_runs(experiment_names=["clipgraphs"], output_format="list")
    assert found.info.status == "FINISHED"
    params = found.data.params
    assert params["method"] == "baseline" and params["encoder"] == "vit"
    assert params["encoder.source.embeddings"] == "clip_ViT-H_14"
    assert found.data.metrics["test_mAP"] == pytest.approx(mAP)
    assert {"test_hit1", "test_hit3", "test_hit5", "test_mrr", "test_n_objects"} <= set(found.data.metrics)
    artifacts = {a.path for a in client.list_artifacts(found.info.run_id)}
    assert {"config.yaml", "test_ranked_rooms.txt", "test_per_object.csv", "test_confusion.csv"} <= artifacts
    ranked = mlflow.artifacts.load_text(f"runs:/{found.info.run_id}/test_ranked_rooms.txt").splitlines()
    assert len(ranked) == 269
    obj, rooms = ranked[0].split(": ")
    assert obj == "action_figure" and len(rooms.split(", ")) == 17


def test_a_failing_job_marks_its_run_failed(tracking_uri, tmp_path):
    cfg = compose_config(["method=baseline"], tmp_path)
    with pytest.raises(RuntimeError, match="boom"):
        with tracked_run(cfg, {"method": "baseline"}, "python -m cg.run"):
            raise RuntimeError("boom")
    (found,) = mlflow.search_runs(experiment_names=["clipgraphs"], output_format="list")
    assert found.info.status == "FAILED"
