"""The main job's path on the real data: method=clipgraphs and method=zero_shot through cg.run."""
import mlflow
import pytest
import torch
from mlflow.tracking import MlflowClient

from cg import data
from cg.model.checkpoint import load_released
from cg.run import run
from cg.train.trainer import make_model
from tests.conftest import compose_config


def only_run():
    (found,) = mlflow.search_runs(experiment_names=["clipgraphs"], output_format="list")
    return found


def test_clipgraphs_run_logs_curves_and_artifacts(real_data, tracking_uri, tmp_path):
    cfg = compose_config(["train.epochs=10", "train.eval_every=2"], tmp_path)
    cfg.train.tsne = True
    run(cfg)
    found = only_run()
    client = MlflowClient(tracking_uri)
    for key in ("arch", "protocol", "features", "loss", "edges", "sampling", "model", "seed"):
        assert key in found.data.params, key
    assert len(client.get_metric_history(found.info.run_id, "train_loss")) == 10
    assert len(client.get_metric_history(found.info.run_id, "val_mAP")) == 6  # epoch 0 and every 2nd
    assert found.data.metrics["test_n_objects"] == 132
    assert (found.data.tags["cg.graph.nodes_objects"], found.data.tags["cg.graph.nodes_rooms"]) == ("110", "17")
    artifacts = {a.path for a in client.list_artifacts(found.info.run_id)}
    assert {"model.pt", "tsne.png", "test_affinity.csv", "test_ranked_rooms.txt"} <= artifacts


def test_same_seed_same_metrics(real_data, tracking_uri, tmp_path):
    results = [run(compose_config(["train.epochs=8", "model=gat"], tmp_path)) for _ in range(2)]
    assert results[0] == results[1]


def test_zero_shot_on_unseen_test_objects(real_data, tracking_uri, tmp_path):
    mAP = run(compose_config(["method=zero_shot", "arch=rn50"], tmp_path))
    assert only_run().data.metrics["test_n_objects"] == 132
    assert 0.3 < mAP < 0.6


@pytest.mark.parametrize("override", ["model=mlp", "model=sage", "loss=triplet", "loss=npair", "edges=binary",
                                      "sampling=object_anchor", "sampling=hard_negative", "protocol.split.folds=5",
                                      "edges=no_same_room", "inference.rooms=alone", "arch=convnext"])
def test_each_axis_switches_from_the_command_line(override, real_data, tracking_uri, tmp_path):
    mAP = run(compose_config(["train.epochs=4", *override.split()], tmp_path))
    assert 0 < mAP <= 1


def test_released_checkpoint_loads_into_gcn_vit(real_data, tmp_path):
    cfg = compose_config(["model=gcn", "arch=vit", "model.init=released"], tmp_path)
    model = make_model(cfg)
    released = data.released_checkpoint()
    assert torch.equal(model.convs[0].lin.weight, released["conv1.lin.weight"])
    assert torch.equal(model.convs[2].bias, released["conv3.bias"])
    assert torch.equal(model.head.weight, released["fc3.weight"])


def test_released_checkpoint_refuses_a_mismatched_model(real_data, tmp_path):
    cfg = compose_config(["model=gcn", "arch=convnext"], tmp_path)  # 512-d input, the release is 1024-d
    with pytest.raises(ValueError, match="shape mismatch"):
        load_released(make_model(cfg), data.released_checkpoint())
