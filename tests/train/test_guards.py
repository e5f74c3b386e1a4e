"""The promises that make a verdict trustworthy, watched through a real ``cg.run`` of CLIPGraphs on the real data:
the training graph holds exactly the training objects, selection queries exactly the validation objects,
the test objects are queried once, after training, by the best-validation weights.

Objects are identified by name and by feature row against the raw mirror files (not by counts); the
logged val and test mAPs are recomputed here with scikit-learn from the scores the network produced.
"""
import copy

import numpy as np
import pytest
import torch
from mlflow.tracking import MlflowClient
from sklearn.metrics import average_precision_score

import cg.train.trainer as trainer
from cg.run import run
from tests import reference
from tests.conftest import compose_config, new_store


@pytest.fixture(scope="module")
def watched(real_data, empty_store, tmp_path_factory):
    """One real run, with every graph it built and every query it scored (features, objects, weights, scores)."""
    tmp_path = tmp_path_factory.mktemp("watched")
    tracking_uri = new_store(empty_store, tmp_path / "mlflow.db")
    with pytest.MonkeyPatch.context() as monkeypatch:
        monkeypatch.setenv("MLFLOW_TRACKING_URI", tracking_uri)
        monkeypatch.chdir(tmp_path)
        seen = run_watched(monkeypatch, tmp_path)
    client = MlflowClient(tracking_uri)
    (found,) = client.search_runs([client.get_experiment_by_name("clipgraphs").experiment_id])
    history = {key: sorted((m.step, m.value) for m in client.get_metric_history(found.info.run_id, key))
               for key in ("val_mAP", "train_loss")}
    return seen, found, history


def run_watched(monkeypatch, tmp_path) -> dict:
    seen = {"graphs": [], "queries": []}
    build_graph, affinities = trainer.build_graph, trainer.affinities

    def watch_build(x_objects, node_object, *args):
        seen["graphs"].append((x_objects.clone(), node_object.clone()))
        return build_graph(x_objects, node_object, *args)

    def watch_affinities(model, graph, queries, node_object, rooms):
        objects, scores = affinities(model, graph, queries, node_object, rooms)
        seen["queries"].append({"x": queries.x.clone(), "objects": objects.clone(), "scores": scores.clone(),
                                "state": copy.deepcopy(model.state_dict())})
        return objects, scores

    monkeypatch.setattr(trainer, "build_graph", watch_build)
    monkeypatch.setattr(trainer, "affinities", watch_affinities)
    run(compose_config(["train.epochs=12", "train.eval_every=2", "train.patience=100"], tmp_path))
    return seen


def names_and_rows(mirror, x, objects):
    """The object names of ``objects`` (indices into objects.txt), after checking ``x`` holds their text rows."""
    all_names = reference.objects(mirror)
    rows, _ = reference.embeddings(mirror, "clip_ViT-H_14")
    assert torch.equal(x.double(), torch.from_numpy(rows[objects.numpy()])), "a node's features are not its object's"
    return [all_names[i] for i in objects.tolist()]


def mean_ap(mirror, names, scores):
    truth = reference.truth_matrix(mirror, names)
    return float(np.mean([average_precision_score(t, s) for t, s in zip(truth, scores.numpy())]))


def test_the_training_graph_holds_exactly_the_training_objects(watched, data_mirror):
    seen, found, _ = watched
    split = reference.split(data_mirror)
    ((x, node_object),) = seen["graphs"]
    names = names_and_rows(data_mirror, x, node_object)
    assert sorted(names) == sorted(split["train"])  # each training object once; no val or test object
    assert found.data.tags["cg.graph.nodes_objects"] == str(len(split["train"]))


def test_selection_queries_only_validation_objects_and_test_objects_come_last(watched, data_mirror):
    seen, found, history = watched
    split = reference.split(data_mirror)
    *validation, test = seen["queries"]
    assert [step for step, _ in history["val_mAP"]] == [0, 2, 4, 6, 8, 10, 12] and len(validation) == 7
    for query, (step, logged) in zip(validation, history["val_mAP"]):
        names = names_and_rows(data_mirror, query["x"], query["objects"])
        assert sorted(names) == sorted(split["val"]), f"epoch {step} validated on other objects"
        assert logged == pytest.approx(mean_ap(data_mirror, names, query["scores"]), abs=1e-9)
    names = names_and_rows(data_mirror, test["x"], test["objects"])
    assert sorted(names) == sorted(split["test"])
    assert found.data.metrics["test_mAP"] == pytest.approx(mean_ap(data_mirror, names, test["scores"]), abs=1e-9)
    assert found.data.metrics["test_n_objects"] == len(split["test"])


def test_the_test_objects_are_scored_by_the_best_validation_weights(watched):
    seen, found, history = watched
    *validation, test = seen["queries"]
    values = [value for _, value in history["val_mAP"]]
    print("val mAP per evaluation:", values)
    best = int(np.argmax(values))  # the first of equal values: a later tie is no improvement
    assert found.data.metrics["best_val_mAP"] == values[best]
    assert found.data.metrics["best_epoch"] == history["val_mAP"][best][0]
    assert set(test["state"]) == set(validation[best]["state"])
    assert all(torch.equal(test["state"][k], validation[best]["state"][k]) for k in test["state"])
    later = [i for i, v in enumerate(values) if i > best]
    assert all(any(not torch.equal(test["state"][k], validation[i]["state"][k]) for k in test["state"]) for i in later)
