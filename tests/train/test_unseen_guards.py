"""No test object reaches training or selection: through ``cg.run.run`` on the real data, for every
unseen method, Housekeep's split and an outer fold of the nested cross-validation.

Two kinds of check. By identity: every row that a fit receives and every object whose label is read is
named (rows are matched to the released embeddings) and must be the selection's objects, exactly.
By perturbation: garbage in place of the test objects' released rooms and annotations leaves every
number of the selection and the test scores unchanged, and garbage test features leave the selection
unchanged; the same garbage on val objects does change the selection (the check can fail).
"""
import dataclasses
import io

import mlflow
import numpy as np
import pandas as pd
import pytest
import torch

import cg.model.adapters
import cg.train.trainer
from cg import data
from cg.features.sources import ReleasedText
from cg.run import run
from cg.train.labels import HousekeepTop, ReleasedLabels
from cg.train.protocol import UnseenObjects
from tests.conftest import compose_config

QUICK = ["method.adapter.steps=20"]
CASES = {  # name: (overrides, selection)
    "prototypes-cv": (["method=prototypes", "selection=cv", "method.search.pull=[1.0,0.01]",
                       "method.search.temperature=[0.05,0.01]", *QUICK], "cv"),
    "prototypes-val-housekeep": (["method=prototypes", "labels=housekeep_top", "method.search.pull=[1.0,0.01]",
                                  "method.search.temperature=0.02", *QUICK], "val"),
    "wise-cv-ensemble": (["method=wise", "selection=cv", "arch=ensemble_mean", "method.search.alpha=[0.0,0.5,1.0]",
                          "method.search.temperature=0.02", *QUICK], "cv"),
    "cache-cv": (["method=cache", "selection=cv", "method.search.alpha=[0.0,5.0]", "method.search.beta=[1.0,5.0]"], "cv"),
    "room-nodes-cv": (["model=room_nodes", "selection=cv", "selection.folds=3", "train.epochs=4", "train.eval_every=2",
                       "train.lr=0.05"], "cv"),
    "room-nodes-cv-category": (["model=room_nodes", "selection=cv_category", "selection.folds=3", "train.epochs=4",
                                "train.eval_every=2", "train.lr=0.05"], "cv"),
    "room-nodes-val": (["model=room_nodes", "train.epochs=10", "train.eval_every=2", "train.lr=0.05"], "val"),
    "nested-fold-prototypes": (["method=prototypes", "selection=cv", "protocol.split.folds=5", "protocol.split.fold=3",
                                "method.search.pull=[1.0,0.01]", "method.search.temperature=0.02", *QUICK], "cv"),
    "ours-unseen": (["+experiment=ours_unseen", "method.search.pull=[1.0,0.01]", "method.search.temperature=0.02",
                     *QUICK], "cv"),
    "nested-fold-ours-unseen": (["+experiment=ours_unseen", "protocol.split.folds=5", "protocol.split.fold=1",
                                 "method.search.pull=[1.0,0.01]", "method.search.temperature=0.02", *QUICK], "cv"),
}


def groups(overrides: list[str]) -> dict[str, set[str]]:
    """The run's train / val / test object names, computed here from the protocol itself."""
    names = data.objects()
    if "protocol.split.folds=5" not in overrides:
        return {k: set(v) for k, v in data.housekeep_split().items()}
    fold = int(next(o for o in overrides if o.startswith("protocol.split.fold=")).split("=")[1])
    features = ReleasedText("clip_RN50")()
    split = UnseenObjects(folds=5, fold=fold, seed=0)(features)
    return {k: {names[i] for i in features.node_object[getattr(split, k)].tolist()} for k in ("train", "val", "test")}


def row_names() -> dict[bytes, str]:
    """Every row a fit can receive -> its object's name: each backbone's released text embedding, and the
    ensembles' concatenated rows and their per-backbone blocks."""
    names, table = data.objects(), {}
    stems = ["clip_ViT-H_14", "clip_RN50", "clip_convnext_base"]
    ensemble = ReleasedText(stems)()
    for x in [*(ReleasedText(stem)().x for stem in stems), ensemble.x, *(ensemble.x[:, cols] for _, cols in ensemble.blocks)]:
        table.update({row.contiguous().numpy().tobytes(): name for row, name in zip(x, names)})
    return table


def named(rows: torch.Tensor, table: dict[bytes, str]) -> set[str]:
    return {table.get(r.contiguous().numpy().tobytes(), "<unknown row>") for r in rows}


class Spy:
    """Records which objects reach each fit and each label source."""

    def __init__(self, monkeypatch, table):
        self.fitted, self.labelled = [], []
        for module, name, rows_at in ((cg.model.adapters, "fit_table", 0), (cg.model.adapters, "cache_logits", 1),
                                      (cg.train.trainer, "build_graph", 0)):
            monkeypatch.setattr(module, name, self._wrap(getattr(module, name), rows_at, table))
        for source in (ReleasedLabels, HousekeepTop):
            original = source.__call__
            monkeypatch.setattr(source, "__call__", self._labels(original))
        original_scores = cg.train.trainer.annotation_scores
        monkeypatch.setattr(cg.train.trainer, "annotation_scores",
                            lambda objects, *a: (self.labelled.append(set(objects)), original_scores(objects, *a))[1])

    def _wrap(self, fn, rows_at, table):
        def spied(*args, **kwargs):
            self.fitted.append(named(args[rows_at], table))
            return fn(*args, **kwargs)
        return spied

    def _labels(self, original):
        def spied(source, names, *args):
            self.labelled.append(set(names))
            return original(source, names, *args)
        return spied


@pytest.mark.parametrize("case", list(CASES))
def test_fits_and_labels_see_exactly_the_selection_objects(case, real_data, tracking_uri, tmp_path, monkeypatch):
    overrides, selection = CASES[case]
    table = row_names()
    spy = Spy(monkeypatch, table)
    run(compose_config(overrides, tmp_path))
    split = groups(overrides)
    known = split["train"] | split["val"] if selection == "cv" else split["train"]
    assert spy.fitted and spy.labelled
    for seen in spy.fitted + spy.labelled:
        assert not seen & split["test"], f"{case}: test objects {sorted(seen & split['test'])[:5]} reached a fit"
        assert seen <= split["train"] | split["val"]
    # the final fit is on exactly the selection's objects (train + val for cv, train for val)
    assert spy.fitted[-1] == known
    labelled = set().union(*spy.labelled)
    assert split["train"] <= labelled <= split["train"] | split["val"]


def artifacts(run_id: str) -> dict[str, pd.DataFrame]:
    found = {}
    for name in ("selection.csv", "test_affinity.csv"):
        try:
            found[name] = pd.read_csv(io.StringIO(mlflow.artifacts.load_text(f"runs:/{run_id}/{name}")))
        except Exception:  # graph runs have no selection table
            pass
    return found


def outcome(overrides, tmp_path) -> dict:
    """What selection produced (its table, or the val curve and the chosen epoch) and the test scores."""
    run(compose_config(overrides, tmp_path))
    found = mlflow.search_runs(experiment_names=["clipgraphs"], output_format="list", order_by=["start_time DESC"])[0]
    client = mlflow.tracking.MlflowClient()
    curve = [(m.step, m.value) for m in client.get_metric_history(found.info.run_id, "val_mAP")]
    keys = [k for k in found.data.metrics if k.startswith(("best_", "chosen_", "selection_"))]
    return {"selection": {k: found.data.metrics[k] for k in keys}, "curve": sorted(curve),
            **artifacts(found.info.run_id)}


def poison(monkeypatch, objects: set[str], features=False, truth=False, annotations=False):
    """Garbage in place of these objects' text embeddings, released rooms and/or annotations."""
    names, rooms = data.objects(), data.rooms()
    rows = [names.index(o) for o in sorted(objects)]
    generator = torch.Generator().manual_seed(7)
    if features:
        original = data.text_embeddings

        def embeddings(stem):
            x, r = original(stem)
            x = x.clone()
            x[rows] = torch.nn.functional.normalize(torch.randn(len(rows), x.shape[1], generator=generator), dim=1)
            return x, r
        monkeypatch.setattr(data, "text_embeddings", embeddings)
    if truth:
        original_truth = data.ground_truth()
        moved = {o: rooms[(rooms.index(r) + 5) % len(rooms)] if o in objects else r for o, r in original_truth.items()}
        monkeypatch.setattr(data, "ground_truth", lambda: moved)
    if annotations:
        notes = data.housekeep_annotations()
        ranks = notes.ranks.copy()
        ranks[:, rows, :] = np.random.default_rng(7).integers(-9, 9, size=ranks[:, rows, :].shape)
        monkeypatch.setattr(data, "housekeep_annotations", lambda: dataclasses.replace(notes, ranks=ranks))


def same(a: dict, b: dict, keys) -> bool:
    return all((a[k].equals(b[k]) if isinstance(a[k], pd.DataFrame) else a[k] == b[k]) for k in keys if k in a)


@pytest.mark.parametrize("case", ["prototypes-cv", "prototypes-val-housekeep", "cache-cv", "room-nodes-cv",
                                  "nested-fold-prototypes", "ours-unseen"])
def test_garbage_test_objects_change_nothing_but_garbage_val_objects_do(case, real_data, tracking_uri, tmp_path,
                                                                        monkeypatch):
    overrides, _ = CASES[case]
    split = groups(overrides)
    clean = outcome(overrides, tmp_path)
    with monkeypatch.context() as patch:
        poison(patch, split["test"], truth=True, annotations=True)
        assert same(outcome(overrides, tmp_path), clean, ["selection", "curve", "selection.csv", "test_affinity.csv"])
    with monkeypatch.context() as patch:
        poison(patch, split["test"], features=True)
        assert same(outcome(overrides, tmp_path), clean, ["selection", "curve", "selection.csv"])
    with monkeypatch.context() as patch:  # reversed: the val objects do take part in selection
        poison(patch, split["val"], truth=True, annotations=True)
        assert not same(outcome(overrides, tmp_path), clean, ["selection", "curve", "selection.csv"])
