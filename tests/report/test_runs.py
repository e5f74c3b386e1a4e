"""Which runs of a store the reports leave out as unfinished, and why, counted on a real MLflow store."""
from mlflow.tracking import MlflowClient

from cg.report.runs import unfinished
from cg.tracking.liveness import FAILURE_TAG
from tests.conftest import new_store


def test_unfinished_runs_are_counted_by_why(empty_store, tmp_path):
    uri = new_store(empty_store, tmp_path / "mlflow.db")
    client = MlflowClient(uri)
    exp = client.create_experiment("clipgraphs", artifact_location=(tmp_path / "artifacts").as_uri())
    ends = {"died": ("FAILED", {FAILURE_TAG: "heartbeat lost"}), "raised": ("FAILED", {}), "pruned": ("KILLED", {}),
            "pruned again": ("KILLED", {}), "done": ("FINISHED", {}), "running": (None, {})}
    for role in ("job", "trial", "multirun"):  # a multirun's parent evaluates nothing: never counted
        for name, (status, tags) in ends.items():
            run = client.create_run(exp, tags={"cg.role": role, **tags}, run_name=name).info.run_id
            if status:
                client.set_terminated(run, status)
    assert unfinished(uri, "clipgraphs") == {"process died": 2, "failed": 2, "stopped": 4, "running": 2}
    assert unfinished(uri, "clipgraphs", roles=("trial",)) == {"process died": 1, "failed": 1, "stopped": 2, "running": 1}
    assert unfinished(uri, "no such experiment") == {}
