"""The main job's path on the real data: method=clipgraphs and method=zero_shot through cg.run."""
import mlflow
import pytest
import torch
from mlflow.tracking import MlflowClient

from cg import data
from cg.model.checkpoint import load_released
from cg.run import run
from cg.train.trainer import make_model
from tests import reference
from tests.conftest import compose_config, new_store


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
    assert {"model.pt", "predictor.pt", "tsne.png", "test_affinity.csv", "test_ranked_rooms.txt", "test_confusion.csv",
            "test_confusion.png"} <= artifacts
    local = tmp_path / "artifacts"
    client.download_artifacts(found.info.run_id, "", str(local))
    weights = torch.load(local / "model.pt", weights_only=True)
    bundle = torch.load(local / "predictor.pt", weights_only=True)
    assert weights.keys() == bundle["state_dict"].keys()
    for key, value in weights.items():
        torch.testing.assert_close(value, bundle["state_dict"][key], rtol=0, atol=0)
    # resolved: the bundle is read without the config groups that filled it
    assert bundle["net"]["in_dim"] == 1024 and "${" not in bundle["config"] and "in_dim: 1024" in bundle["config"]


def test_without_figures_a_run_keeps_the_confusion_counts_and_renders_no_heatmap(real_data, tracking_uri, tmp_path):
    run(compose_config(["method=zero_shot", "tracking.figures=false"], tmp_path))
    artifacts = {a.path for a in MlflowClient(tracking_uri).list_artifacts(only_run().info.run_id)}
    assert {"test_confusion.csv", "test_confusion.json"} <= artifacts and "test_confusion.png" not in artifacts


def test_same_seed_same_metrics(real_data, tracking_uri, tmp_path):
    results = [run(compose_config(["train.epochs=8", "model=gat"], tmp_path)) for _ in range(2)]
    assert results[0] == results[1]


@pytest.mark.parametrize("arch, embeddings", [("rn50", "clip_RN50"), ("vit", "clip_ViT-H_14")])
def test_zero_shot_on_unseen_test_objects(real_data, data_mirror, tracking_uri, tmp_path, arch, embeddings):
    mAP = run(compose_config(["method=zero_shot", f"arch={arch}"], tmp_path))
    metrics = only_run().data.metrics
    # the same numbers from the raw files: cosine of the 132 test objects' text rows to the rooms', scikit-learn AP
    want = reference.text_zero_shot(data_mirror, embeddings, reference.split(data_mirror)["test"])
    assert metrics["test_n_objects"] == 132
    assert mAP == pytest.approx(want["mAP"], abs=1e-6) and metrics["test_mAP"] == mAP
    for k in (1, 3, 5):
        assert metrics[f"test_hit{k}"] == pytest.approx(want[f"hit{k}"], abs=1e-12), k
    assert_released_split_rooms(only_run().data.tags, data_mirror)


def assert_released_split_rooms(tags: dict, mirror) -> None:
    """Each part's ``cg.split.rooms`` tag counts its objects' released rooms, computed from the raw files."""
    truth, rooms = reference.true_room(mirror), reference.rooms(mirror)
    for part, objects in reference.split(mirror).items():
        counted = [sum(truth[o] == room for o in objects) for room in rooms]
        assert tags[f"cg.split.rooms.{part}"] == ",".join(f"{r}:{n}" for r, n in zip(rooms, counted)), part


def test_a_graph_trained_on_annotation_labels_tags_the_released_rooms(real_data, data_mirror, tracking_uri, tmp_path):
    run(compose_config(["labels=housekeep_top", "train.epochs=2"], tmp_path))  # 28 of 269 rooms agree
    assert_released_split_rooms(only_run().data.tags, data_mirror)


def metric_history(run_id: str, key: str) -> list[float]:
    return [m.value for m in sorted(MlflowClient().get_metric_history(run_id, key), key=lambda m: m.step)]


@pytest.fixture(scope="module")
def default_run(real_data, empty_store, tmp_path_factory):
    """train_loss and metrics of the default configuration at 4 epochs, the baseline every axis must move."""
    tmp_path = tmp_path_factory.mktemp("default")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("MLFLOW_TRACKING_URI", new_store(empty_store, tmp_path / "mlflow.db"))
        patch.chdir(tmp_path)
        run(compose_config(["train.epochs=4"], tmp_path))
        found = only_run()
        return metric_history(found.info.run_id, "train_loss"), found.data.metrics


@pytest.mark.parametrize("override", ["model=mlp", "model=sage", "loss=triplet", "loss=npair", "edges=binary",
                                      "sampling=object_anchor", "sampling=hard_negative", "protocol.split.folds=5",
                                      "edges=no_same_room", "inference.rooms=alone", "arch=convnext"])
def test_each_axis_switches_from_the_command_line(override, default_run, real_data, tracking_uri, tmp_path):
    mAP = run(compose_config(["train.epochs=4", *override.split()], tmp_path))
    found = only_run()
    key, value = override.split("=")
    assert found.data.params[key] == value  # the choice is what ran and what was logged
    metrics, losses = found.data.metrics, metric_history(found.info.run_id, "train_loss")
    val = metric_history(found.info.run_id, "val_mAP")
    assert len(losses) == 4 and len(val) == 2  # epoch 0 and the last epoch
    assert metrics["test_mAP"] == mAP and metrics["best_val_mAP"] == max(val)
    default_losses, default_metrics = default_run
    changed = losses != default_losses or any(metrics[k] != default_metrics[k] for k in ("test_mAP", "best_val_mAP"))
    assert changed, f"{override} ran exactly as the default configuration"
    splits = [int(found.data.tags[f"cg.split.{s}"]) for s in ("train", "val", "test")]
    assert sum(splits) == 269 and metrics["test_n_objects"] == splits[2]
    # Housekeep's split, or folds 0 (test) and 1 (val) of 5 over 269 objects: sizes 54, 54, 54, 54, 53
    assert splits == ([161, 54, 54] if key == "protocol.split.folds" else [110, 27, 132])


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
