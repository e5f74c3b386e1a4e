"""Every entry point of the README, run the way the README writes it: a fresh interpreter, from the repository
root, in a plain environment (``tests/cli.py``); each checks what the command printed and left behind."""
from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

from tests.cli import ROOT, User, one_line_error, tiny_clip_dir

ENTRY_POINTS = ["cg.run", "cg.sweep", "cg.report", "cg.predict", "cg.data", "cg.features"]


@pytest.fixture(scope="module")
def user(tmp_path_factory) -> User:
    """One user for the module: the data is fetched once, runs accumulate in one store."""
    user = User(tmp_path_factory.mktemp("user"))
    done = user.run("python -m cg.data fetch")  # CG_DATA_SOURCE points at the mirror, as in CI
    assert done.stdout.strip().endswith(f"25 fetched into {user.home / 'data'}")
    return user


def git_status() -> str:
    return subprocess.run(["git", "status", "--porcelain"], cwd=ROOT, capture_output=True, text=True).stdout


@pytest.mark.parametrize("module", ENTRY_POINTS)
def test_help_works_from_a_plain_shell(user, module):
    done = user.run(f"python -m {module} --help")
    assert "usage" in done.stdout.lower() or "== Config ==" in done.stdout
    assert done.stderr == ""  # no warning of a library on a plain --help
    if module == "cg.run":  # the schemas live in Python: no "base" option in any group
        groups = done.stdout.split("== Configuration groups ==")[1].split("== Config ==")[0]
        options = {line.split(": ")[0]: line.split(": ")[1].split(", ") for line in groups.splitlines() if ": " in line}
        assert not any("base" in names for names in options.values())
        assert options["loss"] == ["clipgraphs", "infonce", "margin", "npair", "triplet"]


def test_data_verify_after_fetch(user):
    assert user.run("python -m cg.data verify").stdout.strip() == f"25 files verified in {user.home / 'data'}"
    again = user.run("python -m cg.data fetch")
    assert "0 fetched into" in again.stdout and "up to date: clipgraphs/objects.txt" in again.stdout


def test_table_one_then_the_report(user):
    before = git_status()
    done = user.run("python -m cg.run -m method=baseline encoder=vit,rn50,convnext,roberta,glove")
    runs = {user.params(r["run_uuid"])["encoder"]: r for r in user.runs("name like 'baseline%'")}
    assert sorted(runs) == ["convnext", "glove", "rn50", "roberta", "vit"]
    assert {r["status"] for r in runs.values()} == {"FINISHED"}
    vit = runs["vit"]["run_uuid"]
    assert f"{vit}: test mAP {user.metric(vit, 'test_mAP'):.4f}" in done.stdout  # the job's result line
    assert f"#/experiments/{runs['vit']['experiment_id']}/runs/{vit}?workflowType=machine_learning" in done.stdout
    user.run("python -m cg.report")
    reports = user.outputs / "reports"
    page = (reports / "baselines.md").read_text()
    assert f"{user.metric(vit, 'test_mAP'):.3f}" in page
    assert (reports / "README.md").exists() and (reports / ".cg-report").exists()
    assert git_status() == before  # nothing of the checkout was written, the committed reports/ included


def test_training_commands_of_the_readme(user):
    user.run("python -m cg.run loss=triplet edges=binary sampling.k=32 model=mlp")
    user.run("python -m cg.run model.init=released")
    user.run("python -m cg.run +experiment=ours_propagation")
    user.run("python -m cg.run -m arch=vit,rn50,convnext train.progress=false")
    trained = [r for r in user.runs("status = 'FINISHED'") if user.params(r["run_uuid"]).get("method") == "clipgraphs"]
    params = [user.params(r["run_uuid"]) for r in trained]
    assert any(p["loss"] == "triplet" and p["edges"] == "binary" and p["sampling.k"] == "32" and p["model"] == "mlp"
               for p in params)
    assert any(p["model.init"] == "released" and p["model"] == "gcn" for p in params)
    assert any(p["model"] == "propagation" and p["train.lr"] == "0.05" for p in params)
    assert sorted(p["arch"] for p in params if p["model"] == "gcn" and p["model.init"] == "None") == \
        ["convnext", "rn50", "vit"]


def test_predict_a_known_object_from_a_trained_run(user):
    (run,) = [r for r in user.runs("status = 'FINISHED'") if user.params(r["run_uuid"]).get("loss") == "triplet"]
    ranked_by_run = _artifact(user, run, "test_ranked_rooms.txt").splitlines()
    for line in (ranked_by_run[0], ranked_by_run[-1]):  # two test objects of the unseen split
        name, rooms = line.split(": ")
        done = user.run(f"python -m cg.predict --run {run['run_uuid']} --text '{name.replace('_', ' ')}' --json",
                        timeout=120)
        assert done.stderr == ""  # answered from the run's text embeddings: no CLIP model, no hub
        ranked = json.loads(done.stdout)
        scores = [row["score"] for row in ranked]
        assert len(ranked) == 17 and scores == sorted(scores, reverse=True)
        assert [row["room"] for row in ranked] == [r.strip("[]") for r in rooms.split(", ")]  # as the run ranked
        assert sum(r.startswith("[") for r in rooms.split(", ")) == 1  # the true room marked


def _artifact(user: User, run: dict, name: str) -> str:
    """An artifact of ``run``: the store keeps them beside the database, wherever the command ran."""
    root = Path(run["artifact_uri"].removeprefix("file://"))
    assert root.is_relative_to(user.home)
    return (root / name).read_text()


def test_sweep_then_rerun_its_best(user):
    before = git_status()
    done = user.run("python -m cg.sweep sweeps/temperature_k.yaml --n-trials 2")
    best = user.outputs / "sweeps" / "temperature_k" / "experiment" / "sweep_best_temperature_k.yaml"
    assert done.stdout.strip().splitlines()[-1] == str(best) and best.is_file()
    assert git_status() == before  # the best config is the study's, not a file of conf/
    rerun = next(line for line in best.read_text().splitlines() if line.startswith("# Rerun: "))
    rerun_done = user.run(rerun.removeprefix("# Rerun: "))
    (run_id,) = [r["run_uuid"] for r in user.runs() if r["run_uuid"] in rerun_done.stdout]
    trial = next(line for line in best.read_text().splitlines() if line.startswith("# Overrides: "))
    for choice in trial.split()[-2:]:  # the searched values: loss.temperature=..., sampling.k=...
        key, value = choice.split("=")
        assert float(user.params(run_id)[key]) == float(value)
    user.run("python -m cg.sweep sweeps/temperature_k_rn50.yaml train.lr=0.003 --n-trials 1")
    user.run("python -m cg.run +experiment=best_temperature_k")  # the exported one the main job commits
    assert git_status() == before


def test_an_ablation_axis_in_parallel(user):
    """Two jobs at a time through the joblib launcher on one sqlite store: every job FINISHED under the one
    parent, each with its share of the cores."""
    user.run("python -m cg.run -m +ablation=sampling hydra/launcher=parallel")
    (parent,) = [r for r in user.runs() if "+ablation=sampling" in (r["name"] or "")]
    jobs = [r for r in user.runs() if user.tags(r["run_uuid"]).get("mlflow.parentRunId") == parent["run_uuid"]]
    assert sorted(user.params(r["run_uuid"])["sampling"] for r in jobs) == \
        ["hard_negative", "object_anchor", "room_anchor"]
    assert {r["status"] for r in [parent, *jobs]} == {"FINISHED"}
    assert all(user.params(r["run_uuid"])["ablation"] == "sampling" for r in jobs)
    assert {user.tags(r["run_uuid"])["cg.commit"] for r in jobs} == {user.tags(parent["run_uuid"])["cg.commit"]}
    assert {user.tags(r["run_uuid"])["cg.threads"] for r in jobs} == {str(max(os.cpu_count() // 2, 1))}


def test_images_from_a_synthetic_tree_to_a_prediction(user):
    """synth -> extract -> Tables II-IV runs -> report -> predict --image, with a random-init open_clip model
    folder standing in for the backbone (the IRONA images and CLIP weights cannot be had here)."""
    tree, arch = user.home / "irona", f"arch.model=local-dir:{tiny_clip_dir(user.home / 'tiny-clip')} arch.dim=32"
    user.run(f"python -m cg.features synth --out {tree} --objects 12 --images-per-object 6")
    extracted = user.run(f"python -m cg.features extract {arch} arch.pretrained=null images={tree}")
    assert "images: 72 (72 encoded, 0 from the cache)" in extracted.stdout  # a rerun's cache: test_features_cli
    common = f"protocol=seen features=images {arch} arch.pretrained=null images={tree} sampling.k=5"
    user.run(f"python -m cg.run -m method=zero_shot,clipgraphs {common}")  # Tables II, III
    user.run(f"python -m cg.run -m inference=text {common}")  # Table IV
    image_runs = [r for r in user.runs("status = 'FINISHED'") if user.params(r["run_uuid"]).get("features") == "images"]
    assert len(image_runs) == 3
    for run in image_runs:
        assert user.tags(run["run_uuid"])["cg.features.random_init"] == "true"
        assert user.metric(run["run_uuid"], "test_n_objects") == 12
        assert user.tags(run["run_uuid"])["cg.split.test"] == str(2 * 12)  # 6 images -> 3:1:2
    user.run("python -m cg.report --out {}".format(user.home / "image-reports"))
    page = (user.home / "image-reports" / "images.md").read_text()
    others = page.split("## Other configurations")[1]
    for table in ("Table II", "Table III", "Table IV"):
        section = page.split(table)[1].split("##")[0]
        rows = {line.split("|")[1].strip(): line for line in section.splitlines() if line.startswith("| ")}
        # a 32-d random-init encoder is not the ViT-H/14 of the cell's command: listed, never in a cell
        assert all("not run: needs image features" in rows[name] for name in ("ViT", "RN50", "ConvNeXt"))
        said = next(line for line in others.splitlines() if line.startswith(f"- {table}, ViT: "))
        assert "ran another configuration" in said and "`arch.dim=32` (recipe: 1024)" in said
    trained = next(r for r in image_runs if user.params(r["run_uuid"])["method"] == "clipgraphs"
                   and user.params(r["run_uuid"])["inference"] == "nodes")
    image = next((tree / sorted(p.name for p in tree.iterdir())[0]).iterdir())
    ranked = json.loads(user.run(f"python -m cg.predict --run {trained['run_uuid']} --image {image} --json").stdout)
    assert len(ranked) == 17 and [r["score"] for r in ranked] == sorted((r["score"] for r in ranked), reverse=True)


def test_import_released_without_the_released_files_says_how_to_get_them(user):
    done = user.run("python -m cg.features import-released --arch vit", expect=None)
    one_line_error(done, "train110_clip_ViT-H_14_features.npy", "--include-large")
