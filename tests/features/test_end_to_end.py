"""Synthetic IRONA tree -> extraction -> protocol=seen features=images training -> MLflow -> report -> predict."""
import json

import mlflow
import pytest

from cg import data
from cg.features.synth import synth_tree
from cg.predict import main as predict
from cg.report.__main__ import main as report
from cg.run import run
from tests.conftest import compose_config


@pytest.fixture
def irona(real_data, tmp_path):
    """Two real objects from each of three rooms, 12 generated images each."""
    truth = data.ground_truth()
    by_room: dict[str, list[str]] = {}
    for name in data.objects():
        by_room.setdefault(truth[name], []).append(name)
    objects = [o for room in ("bathroom", "kitchen", "garage") for o in by_room[room][:2]]
    root = tmp_path / "irona"
    synth_tree(root, objects, images_per_object=12, seed=0, size=32)
    return root, objects


@pytest.mark.slow
def test_images_end_to_end(irona, tiny_model, tracking_uri, tmp_path, capsys):
    root, objects = irona
    common = ["protocol=seen", "features=images", "arch=rn50", f"arch.model={tiny_model}", "arch.dim=32",
              "arch.pretrained=null", f"images={root}", f"paths.features_dir={tmp_path / 'features'}",
              "extract.device=cpu", "extract.workers=1", "extract.objects=folders", "train.epochs=20",
              "sampling.k=5"]
    for extra in (["method=zero_shot"], [], ["inference=text"]):
        run(compose_config([*common, *extra], tmp_path))
    runs = mlflow.search_runs(experiment_names=["clipgraphs"], output_format="list")
    assert len(runs) == 3 and all(r.info.status == "FINISHED" for r in runs)
    for found in runs:
        assert found.data.tags["cg.features.random_init"] == "true"
        assert found.data.metrics["test_n_objects"] == len(objects)
        assert found.data.metrics["split_test"] == 4 * len(objects)  # 12 images -> 6:2:4
    report(["--out", str(tmp_path / "reports"), "--tracking-uri", tracking_uri])
    page = (tmp_path / "reports" / "images.md").read_text()
    for table in ("Table II", "Table III", "Table IV"):
        section = page.split(table)[1].split("##")[0]
        assert "RN50 (synthetic: random-init encoder)" in section
        vit = next(line for line in section.splitlines() if line.startswith("| ViT "))
        assert "not run: needs image features" in vit and "| -  " in vit

    trained = next(r for r in runs if r.data.params["method"] == "clipgraphs" and r.data.params["inference"] == "nodes")
    capsys.readouterr()
    predict(["--run", trained.info.run_id, "--image", str(next((root / objects[0]).iterdir())), "--json",
             "--tracking-uri", tracking_uri])
    by_image = json.loads(capsys.readouterr().out)
    predict(["--run", trained.info.run_id, "--text", "whisk", "--json", "--tracking-uri", tracking_uri])
    by_text = json.loads(capsys.readouterr().out)
    for ranked in (by_image, by_text):
        assert sorted(r["room"] for r in ranked) == sorted(data.rooms())
        assert [r["score"] for r in ranked] == sorted((r["score"] for r in ranked), reverse=True)
