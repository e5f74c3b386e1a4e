"""method=prototypes|wise|cache through cg.run on the real data: what a run logs, that each method starts at
zero-shot CLIP, the backbone ensembles, and +experiment=ours_unseen as a user runs it."""
import io
import os
import subprocess
import sys

import mlflow
import numpy as np
import pandas as pd
import pytest
import torch
import torch.nn.functional as F

from cg.features.sources import ReleasedText
from cg.run import run
from tests.conftest import ROOT, compose_config

STEMS = ["clip_ViT-H_14", "clip_RN50", "clip_convnext_base"]


def newest():
    return mlflow.search_runs(experiment_names=["clipgraphs"], output_format="list", order_by=["start_time DESC"])[0]


def artifact(run, name) -> pd.DataFrame:
    return pd.read_csv(io.StringIO(mlflow.artifacts.load_text(f"runs:/{run.info.run_id}/{name}")))


def test_a_cv_run_logs_its_selection_and_its_choice(real_data, tracking_uri, tmp_path):
    run(compose_config(["method=prototypes", "selection=cv", "arch=rn50", "method.adapter.steps=40",
                        "method.search.pull=[1.0,0.01]", "method.search.temperature=[0.05,0.02]"], tmp_path))
    found = newest()
    metrics, params = found.data.metrics, found.data.params
    assert params["method"] == "prototypes" and params["selection"] == "cv" and params["labels"] == "released"
    assert metrics["test_n_objects"] == 132 and metrics["selection_rounds"] == 5 and metrics["selection_candidates"] == 4
    table = artifact(found, "selection.csv")
    assert len(table) == 4 and table["chosen"].sum() == 1
    chosen = table[table["chosen"]].iloc[0]
    assert (chosen["pull"], chosen["temperature"]) == (metrics["chosen_pull"], metrics["chosen_temperature"])
    assert chosen["mean"] == pytest.approx(table["mean"].max())
    rounds = table[[f"round_{f}" for f in range(5)]]
    assert np.allclose(rounds.mean(axis=1), table["mean"])
    assert metrics["best_val_cv_mAP"] == pytest.approx(chosen["mean"]) == pytest.approx(metrics["best_val_mAP"])
    assert len(artifact(found, "test_affinity.csv")) == 132


def test_val_selection_logs_no_cv_objective(real_data, tracking_uri, tmp_path):
    run(compose_config(["method=cache", "arch=rn50"], tmp_path))
    metrics = newest().data.metrics
    assert metrics["selection_rounds"] == 1 and "best_val_cv_mAP" not in metrics and "best_val_mAP" in metrics


@pytest.mark.parametrize("overrides", [
    ["method=prototypes", "method.search.pull=1e9", "method.search.temperature=0.02"],
    ["method=wise", "method.search.alpha=0.0", "method.search.temperature=0.02"],
    ["method=cache", "method.search.alpha=0.0", "method.search.beta=5.0"],
], ids=["prototypes-pulled", "wise-alpha-0", "cache-alpha-0"])
def test_each_adapter_starts_at_zero_shot(overrides, real_data, tracking_uri, tmp_path):
    zero = run(compose_config(["method=zero_shot", "arch=rn50"], tmp_path))
    adapted = run(compose_config([*overrides, "arch=rn50", "method.adapter.steps=40"]
                                 if "method=cache" not in overrides else [*overrides, "arch=rn50"], tmp_path))
    assert adapted == pytest.approx(zero, abs=1e-6)


def test_training_moves_away_from_zero_shot_where_selection_rewards_it(real_data, tracking_uri, tmp_path):
    zero = run(compose_config(["method=zero_shot", "arch=rn50"], tmp_path))
    run(compose_config(["method=prototypes", "selection=cv", "arch=rn50", "method.adapter.steps=100",
                        "method.search.pull=[1e9,0.01]", "method.search.temperature=0.02"], tmp_path))
    found = newest()
    assert found.data.metrics["chosen_pull"] == 0.01  # the CV folds prefer the trained table to zero-shot
    assert found.data.metrics["test_mAP"] != pytest.approx(zero)


def test_concatenated_backbones_score_the_mean_of_their_cosines(real_data):
    together = ReleasedText(STEMS)()
    assert [(name, cols.stop - cols.start) for name, cols in together.blocks] == list(zip(STEMS, [1024, 1024, 512]))
    assert torch.allclose(together.x.norm(dim=1), torch.ones(269), atol=1e-5)
    cosines = [F.normalize(ReleasedText(s)().x, dim=1) @ F.normalize(ReleasedText(s)().rooms, dim=1).T for s in STEMS]
    assert torch.allclose(together.x @ together.rooms.T, torch.stack(cosines).mean(dim=0), atol=1e-5)


def test_the_mean_ensemble_selects_each_backbone_and_averages_their_probabilities(real_data, tracking_uri, tmp_path):
    run(compose_config(["method=cache", "arch=ensemble_mean", "method.search.alpha=[0.0,5.0]",
                        "method.search.beta=5.0", "method.search.temperature=0.05"], tmp_path))
    found = newest()
    for stem in STEMS:
        assert f"chosen_{stem}_alpha" in found.data.metrics
    table = artifact(found, "selection.csv")
    assert sorted(table["member"].unique()) == sorted(STEMS) and table["chosen"].sum() == 3
    # with alpha = 0 for every member the ensemble is the mean of the zero-shot probabilities
    run(compose_config(["method=cache", "arch=ensemble_mean", "method.search.alpha=0.0", "method.search.beta=5.0",
                        "method.search.temperature=0.05"], tmp_path))
    scores = artifact(newest(), "test_affinity.csv").set_index("Unnamed: 0")
    members = []
    for stem in STEMS:
        f = ReleasedText(stem)()
        rows = [f.objects.index(o) for o in scores.index]
        members.append(torch.softmax(F.normalize(f.x[rows], dim=1) @ F.normalize(f.rooms, dim=1).T / 0.05, dim=1))
    assert np.allclose(scores.to_numpy(), torch.stack(members).mean(dim=0).numpy(), atol=1e-5)


def test_ours_unseen_runs_as_a_user_types_it_on_any_outer_fold(real_data, tmp_path):
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    env = {**os.environ, "MLFLOW_TRACKING_URI": uri, "PYTHONPATH": str(ROOT)}
    command = [sys.executable, "-m", "cg.run", "+experiment=ours_unseen", "arch=rn50", "protocol.split.folds=5",
               "protocol.split.fold=2", "protocol.split.seed=3", "method.adapter.steps=20",
               f"hydra.run.dir={tmp_path / 'out'}"]
    done = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    mlflow.set_tracking_uri(uri)
    found = newest()
    params, metrics = found.data.params, found.data.metrics
    assert params["experiment"] == "ours_unseen" and params["method"] == "prototypes"
    assert params["selection"] == "cv_category" and params["labels"] == "mixed"
    assert (params["protocol.split.folds"], params["protocol.split.fold"], params["protocol.split.seed"]) == ("5", "2", "3")
    assert metrics["test_n_objects"] in (53, 54) and metrics["selection_rounds"] == 5
    tags = found.data.tags
    assert sum(int(tags[f"cg.split.{part}"]) for part in ("train", "val", "test")) == 269


def test_the_concatenated_ensemble_is_one_fit_on_all_columns(real_data, tracking_uri, tmp_path):
    run(compose_config(["method=cache", "arch=ensemble_concat", "method.search.alpha=0.0", "method.search.beta=5.0",
                        "method.search.temperature=0.05"], tmp_path))
    found = newest()
    assert found.data.metrics["chosen_alpha"] == 0.0 and not any(f"_{s}_" in k for k in found.data.metrics for s in STEMS)
    assert artifact(found, "selection.csv")["member"].tolist() == ["ensemble_concat"]
    scores = artifact(found, "test_affinity.csv").set_index("Unnamed: 0")
    together = ReleasedText(STEMS)()
    rows = [together.objects.index(o) for o in scores.index]
    # alpha = 0: zero-shot on the concatenation, i.e. the softmax of the backbones' mean cosine
    want = torch.softmax(together.x[rows] @ together.rooms.T / 0.05, dim=1)
    assert np.allclose(scores.to_numpy(), want.numpy(), atol=1e-5)


def test_a_graph_models_cv_picks_the_earliest_best_epoch_of_the_fold_mean(real_data, tracking_uri, tmp_path):
    run(compose_config(["model=room_nodes", "selection=cv", "selection.folds=3", "train.epochs=6",
                        "train.eval_every=2", "train.lr=0.05"], tmp_path))
    found = newest()
    history = mlflow.tracking.MlflowClient().get_metric_history(found.info.run_id, "val_mAP")
    curve = sorted((m.step, m.value) for m in history)
    assert [step for step, _ in curve] == [0, 2, 4, 6]
    assert all(0 < value <= 1 for _, value in curve)  # a mean over folds of mAPs, not their sum
    top = max(value for _, value in curve)
    metrics = found.data.metrics
    assert metrics["best_val_cv_mAP"] == metrics["best_val_mAP"] == top
    assert metrics["best_epoch"] == metrics["epochs_run"] == next(step for step, value in curve if value == top)
    assert metrics["selection_rounds"] == 3
