"""Which runs fill a report's cells (``cg.report.runs``): the selection by params, the newest run and
configuration, sweep trials kept apart, the statistics; and which runs a store's reports leave out as
unfinished, and why, counted on a real MLflow store."""
import mlflow
import pandas as pd
import pytest
from mlflow.tracking import MlflowClient

from cg.report.runs import (ParentRun, config_key, latest, latest_per, load_runs, mean_std, per_seed, select,
                            split_sweeps, unfinished)
from cg.tracking.liveness import FAILURE_TAG
from tests.conftest import new_store


def test_unfinished_runs_are_counted_by_why(empty_store, tmp_path):
    uri = new_store(empty_store, tmp_path / "mlflow.db")
    client = MlflowClient(uri)
    exp = client.create_experiment("clipgraphs", artifact_location=(tmp_path / "artifacts").as_uri())
    ends = {"died": ("FAILED", {FAILURE_TAG: "heartbeat lost"}), "raised": ("FAILED", {}),
            "raised again": ("FAILED", {}), "pruned": ("KILLED", {}), "pruned again": ("KILLED", {}),
            "done": ("FINISHED", {}), "running": (None, {})}
    for role in ("job", "trial", "multirun"):  # a multirun's parent evaluates nothing: never counted
        for name, (status, tags) in ends.items():
            run = client.create_run(exp, tags={"cg.role": role, **tags}, run_name=name).info.run_id
            if status:
                client.set_terminated(run, status)
    assert unfinished(uri, "clipgraphs") == {"process died": 2, "failed": 4, "stopped": 4, "running": 2}
    assert unfinished(uri, "clipgraphs", roles=("trial",)) == {"process died": 1, "failed": 2, "stopped": 2, "running": 1}
    assert unfinished(uri, "no such experiment") == {}


def _runs(*rows: dict) -> pd.DataFrame:
    """A runs frame as ``load_runs`` gives it (params as strings, oldest first) from ``{key: value}`` rows."""
    return pd.DataFrame([{(k if k.startswith(("metrics.", "tags.")) else f"params.{k}"): v for k, v in row.items()}
                         for row in rows])


def test_select_compares_numbers_as_numbers_and_needs_every_param():
    runs = _runs({"sampling.k": "10", "model": "gcn", "train.tsne": "True"},
                 {"sampling.k": "10.0", "model": "mlp", "train.tsne": "False"},
                 {"sampling.k": "12", "model": "gcn", "train.tsne": "True"})
    assert select(runs, **{"sampling.k": 10}).index.tolist() == [0, 1]  # "10" and "10.0" agree
    assert select(runs, **{"sampling.k": 10, "model": "gcn"}).index.tolist() == [0]
    assert select(runs, **{"train.tsne": "True"}).index.tolist() == [0, 2]  # a bool is not a number
    assert select(runs, **{"model": "gcn", "loss": "triplet"}).empty  # a param no run logged matches none
    assert select(runs).index.tolist() == [0, 1, 2] and select(pd.DataFrame(), model="gcn").empty


def test_the_newest_run_replaces_older_ones():
    runs = _runs({"model": "gcn", "seed": "0", "metrics.test_mAP": 0.1}, {"model": "mlp", "seed": "0"},
                 {"model": "gcn", "seed": "0", "metrics.test_mAP": 0.3}, {"model": None, "seed": "1"})
    assert latest(runs)["params.seed"] == "1" and latest(runs.iloc[0:0]) is None
    assert latest_per(runs, ["model"]).index.tolist() == [1, 2]  # a run without the key is in no cell


def test_per_seed_keeps_the_newest_configurations_newest_run_of_each_seed():
    runs = _runs({"train.lr": "0.01", "seed": "0"}, {"train.lr": "0.01", "seed": "1"},
                 {"train.lr": "0.01", "seed": "1"},  # a rerun of seed 1
                 {"train.lr": "0.1", "seed": "0"}, {"train.lr": "0.1", "seed": "1"}, {"train.lr": "0.1", "seed": "1"})
    assert per_seed(runs).index.tolist() == [3, 5]
    assert per_seed(runs.iloc[:3]).index.tolist() == [0, 2]  # a learning rate rerun never mixes in
    assert per_seed(runs.iloc[:4]).index.tolist() == [3]  # the newest run's configuration, however few its runs
    assert per_seed(_runs({"model": "gcn"}, {"model": "gcn"})).index.tolist() == [1]  # no seed: one seed


def test_a_configuration_is_what_changes_results_not_labels_places_or_what_follows_the_seed():
    runs = _runs({"seed": "0", "protocol.split.seed": "0", "experiment": "a", "train.progress": "True",
                  "tracking.uri": "sqlite:///a.db", "paths.output": "/a", "model": "gcn"},
                 {"seed": "1", "protocol.split.seed": "1", "experiment": "b", "train.progress": "False",
                  "tracking.uri": "sqlite:///b.db", "paths.output": "/b", "model": "gcn"})
    key = config_key(runs)
    assert key[0] == key[1] == "gcn"
    fixed_split = runs.assign(**{"params.protocol.split.seed": "7"})  # the same split seed for every run: a setting
    assert config_key(fixed_split)[0] == config_key(fixed_split)[1] != "gcn"
    assert len(set(config_key(runs.assign(**{"params.model": ["gcn", "mlp"]})))) == 2
    # a setting that equals the seed in one run only is a setting: sampling.k 0 and 5 are two configurations
    assert len(set(config_key(runs.assign(**{"params.sampling.k": ["0", "5"]})))) == 2


def test_sweep_trials_are_kept_apart():
    runs = _runs({"model": "gcn"}, {"model": "gcn", "sweep.study": "temperature_k"}, {"model": "mlp"})
    plain, trials = split_sweeps(runs)
    assert plain.index.tolist() == [0, 2] and trials.index.tolist() == [1]
    plain, trials = split_sweeps(runs.drop(columns=["params.sweep.study"]))
    assert plain.index.tolist() == [0, 1, 2] and trials.empty


def test_mean_std_is_mean_sample_std_and_count_and_absent_without_values():
    column = "metrics.test_mAP"
    assert mean_std(pd.DataFrame({column: [0.4, 0.6, float("nan")]}), "test_mAP") == \
        (0.5, pytest.approx(0.2 / 2 ** 0.5), 2)
    assert mean_std(pd.DataFrame({column: [0.5]}), "test_mAP") == (0.5, 0.0, 1)  # one run: no spread, not NaN
    assert mean_std(pd.DataFrame({column: [float("nan")]}), "test_mAP") is None
    assert mean_std(pd.DataFrame({"metrics.val_mAP": [0.5]}), "test_mAP") is None
    assert mean_std(pd.DataFrame(), "test_mAP") is None


def test_a_parents_wall_time_is_its_span_in_seconds():
    assert ParentRun("python -m cg.run -m", 1_000, 91_500, {}).wall_s == 90.5
    assert ParentRun("python -m cg.run -m", 1_000, None, {}).wall_s is None  # still running


def test_load_runs_reads_the_finished_evaluating_runs_of_the_store_it_is_given_oldest_first(empty_store, tmp_path):
    uri, other = (new_store(empty_store, tmp_path / f"{name}.db") for name in ("mine", "other"))
    client = MlflowClient(uri)
    exp = client.create_experiment("clipgraphs", artifact_location=(tmp_path / "artifacts").as_uri())
    made = {}
    for name, role, status, start in [("late", "job", "FINISHED", 30), ("trial", "trial", "FINISHED", 20),
                                      ("parent", "multirun", "FINISHED", 10), ("live", "job", None, 40),
                                      ("early", "job", "FINISHED", 5)]:
        run = client.create_run(exp, start_time=start, tags={"cg.role": role}, run_name=name)
        client.log_param(run.info.run_id, "model", name)
        if status:
            client.set_terminated(run.info.run_id, status)
        made[name] = run.info.run_id
    MlflowClient(other).create_experiment("clipgraphs")
    mlflow.set_tracking_uri(other)  # whatever the process pointed at before: the store given is read
    runs = load_runs(uri, "clipgraphs")
    assert runs["params.model"].tolist() == ["early", "trial", "late"] and runs.index.tolist() == [0, 1, 2]
    assert "index" not in runs  # the frames of the two roles' searches leave no index column behind
    assert load_runs(uri, "clipgraphs", roles=("trial",))["run_id"].tolist() == [made["trial"]]
    assert load_runs(uri, "clipgraphs", roles=("sweep",)).empty and load_runs(uri, "no such experiment").empty
    assert load_runs(other, "clipgraphs").empty  # an experiment without finished runs
