"""Runs land in a real MLflow store with params, metrics and artifacts; a failure marks the run FAILED."""
import sqlite3

import mlflow
import numpy as np
import pytest
from mlflow.tracking import MlflowClient

from cg.run import run
from cg.tracking.liveness import STOPPED_TAG
from cg.tracking.mlflow_run import tracked_run
from cg.tracking.store import open_store
from tests import reference
from tests.conftest import compose_config


def test_baseline_run_logs_params_metrics_artifacts(real_data, data_mirror, tracking_uri, tmp_path):
    cfg = compose_config(["method=baseline", "encoder=vit"], tmp_path)
    mAP = run(cfg)
    client = MlflowClient(tracking_uri)
    (found,) = mlflow.search_runs(experiment_names=["clipgraphs"], output_format="list")
    assert found.info.status == "FINISHED"
    params = found.data.params
    assert params["method"] == "baseline" and params["encoder"] == "vit"
    assert params["encoder.source.embeddings"] == "clip_ViT-H_14"
    want = reference.text_zero_shot(data_mirror, "clip_ViT-H_14", reference.objects(data_mirror))  # from the raw files
    assert found.data.metrics["test_mAP"] == mAP == pytest.approx(want["mAP"], abs=1e-6)
    for k in (1, 3, 5):
        assert found.data.metrics[f"test_hit{k}"] == pytest.approx(want[f"hit{k}"], abs=1e-12)
    assert {"test_hit1", "test_hit3", "test_hit5", "test_mrr", "test_n_objects"} <= set(found.data.metrics)
    artifacts = {a.path for a in client.list_artifacts(found.info.run_id)}
    assert {"config.yaml", "test_ranked_rooms.txt", "test_per_object.csv", "test_confusion.csv"} <= artifacts
    ranked = mlflow.artifacts.load_text(f"runs:/{found.info.run_id}/test_ranked_rooms.txt").splitlines()
    assert len(ranked) == 269
    obj, rooms = ranked[0].split(": ")
    objects, room_rows = reference.embeddings(data_mirror, "clip_ViT-H_14")
    order = np.argsort(-reference.cosine(objects[:1], room_rows)[0], kind="stable")
    assert obj == "action_figure" and [r.strip("[]") for r in rooms.split(", ")] == [reference.rooms(data_mirror)[i] for i in order]


@pytest.mark.parametrize("stop, status, tag", [(RuntimeError("boom"), "FAILED", None),
                                               (KeyboardInterrupt(), "KILLED", "interrupted")])
def test_a_run_ends_failed_on_a_fault_and_killed_on_ctrl_c_with_what_it_logged(tracking_uri, tmp_path, stop, status, tag):
    """Ctrl-C is the user's stop, not a fault (a fault stays FAILED); the metrics batched so far are written."""
    cfg = compose_config(["method=baseline"], tmp_path)
    with pytest.raises(type(stop)):
        with tracked_run(cfg, {"method": "baseline"}, "python -m cg.run") as tracker:
            tracker.log_metrics({"val_mAP": 0.5}, 0)
            raise stop
    found = MlflowClient(tracking_uri).get_run(tracker.run_id)
    assert found.info.status == status and found.data.tags.get(STOPPED_TAG) == tag
    assert found.data.metrics["val_mAP"] == 0.5


def test_a_store_opened_for_runs_is_sqlite_wal_and_keeps_its_experiment(tracking_uri, tmp_path):
    client, first = open_store(tracking_uri, "clipgraphs")
    _, again = open_store(tracking_uri, "clipgraphs")
    assert first == again == client.get_experiment_by_name("clipgraphs").experiment_id
    with sqlite3.connect(tmp_path / "mlflow.db") as connection:
        assert connection.execute("PRAGMA journal_mode").fetchone() == ("wal",)


def test_a_batched_metric_history_is_complete_when_the_run_ends(tracking_uri, tmp_path):
    cfg = compose_config(["method=baseline"], tmp_path)
    with tracked_run(cfg, {}, "test") as tracker:
        for step in range(50):  # well under a second: nothing is written until the run ends
            tracker.log_metrics({"train_loss": 1.0 / (step + 1)}, step)
        run_id = tracker.run_id
    history = MlflowClient(tracking_uri).get_metric_history(run_id, "train_loss")
    assert sorted(m.step for m in history) == list(range(50))
