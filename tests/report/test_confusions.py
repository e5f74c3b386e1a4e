"""Summing the confusion counts that runs logged (``cg.report.confusions``)."""
import mlflow
import pandas as pd
from mlflow.tracking import MlflowClient

from cg.report.confusions import summed
from tests.conftest import new_store
from tests.report.pages_store import log_confusion, log_run


def test_summed_aligns_rooms_by_name(empty_store, tmp_path):
    uri = new_store(empty_store, tmp_path / "mlflow.db")
    client = MlflowClient(uri)
    exp = client.create_experiment("c", artifact_location=(tmp_path / "artifacts").as_uri())
    first = log_run(client, exp, {"seed": "0"}, {})
    second = log_run(client, exp, {"seed": "1"}, {})
    log_confusion(client, first, [[1, 2], [3, 4]], ["kitchen", "bathroom"])
    log_confusion(client, second, [[5, 0, 1], [0, 6, 0], [2, 0, 7]], ["bathroom", "kitchen", "garage"])
    without = log_run(client, exp, {"seed": "2"}, {})  # an older run, or a failed upload: no confusion table
    mlflow.set_tracking_uri(uri)
    runs = pd.DataFrame({"run_id": [first, without, second],
                         "artifact_uri": [client.get_run(r).info.artifact_uri for r in (first, without, second)]})
    total, n = summed(runs)
    assert n == 2 and list(total.index) == list(total.columns) == ["kitchen", "bathroom", "garage"]
    assert total.to_numpy().tolist() == [[7, 2, 0], [3, 9, 1], [0, 2, 7]]
    assert summed(runs[runs["run_id"] == without]) == (None, 0) and summed(runs.iloc[0:0]) == (None, 0)
