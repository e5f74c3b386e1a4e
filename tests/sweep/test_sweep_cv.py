"""The shipped CV sweeps: their objective is the cross-validation score over train and val objects."""
from __future__ import annotations

import dataclasses

import pytest

from cg.sweep.compose import check_space
from cg.sweep.spec import load_spec
from cg.sweep.study import run_study
from cg.sweep.trial import SweepError
from tests.conftest import ROOT
from tests.sweep.conftest import sweep_runs


CV_SWEEPS = sorted((ROOT / "sweeps").glob("*_cv.yaml"))


def test_every_shipped_sweep_is_tested_here_or_with_the_t_and_k_sweeps():
    shipped = set((ROOT / "sweeps").glob("*.yaml"))
    assert {p.stem for p in CV_SWEEPS} == {"ours_unseen_cv", "prototypes_cv", "room_nodes_cv"}
    assert shipped == set(CV_SWEEPS) | set((ROOT / "sweeps").glob("temperature_k*.yaml"))


@pytest.mark.parametrize("path", CV_SWEEPS, ids=[p.stem for p in CV_SWEEPS])
def test_the_cv_sweeps_compose_at_every_bound(path):
    spec = load_spec(path)
    assert spec.objective == "best_val_cv_mAP"
    assert "selection=cv" in spec.overrides or "+experiment=ours_unseen" in spec.overrides  # cv_category inside
    check_space(spec, list(spec.overrides))


def test_a_cv_sweep_optimises_the_runs_cv_score(real_data, tracking_uri, options):
    spec = dataclasses.replace(load_spec(ROOT / "sweeps" / "prototypes_cv.yaml"), n_trials=2)
    options = dataclasses.replace(options, overrides=("arch=rn50", "method.adapter.steps=20"))
    result = run_study(spec, options, out=lambda line: None)
    _, trials = sweep_runs(tracking_uri, "prototypes_cv")
    assert len(trials) == 2
    by_number = {int(r.data.tags["sweep.trial"]): r for r in trials}
    for trial in result.study.trials:
        run = by_number[trial.number]
        assert run.data.params["selection"] == "cv" and run.data.metrics["selection_candidates"] == 1
        assert float(run.data.params["method.search.pull"]) == pytest.approx(trial.params["method.search.pull"])
        assert trial.value == run.data.metrics["best_val_cv_mAP"] != run.data.metrics["test_mAP"]


def test_the_unseen_sweep_searches_the_label_weight_under_category_folds(real_data, tracking_uri, options):
    spec = dataclasses.replace(load_spec(ROOT / "sweeps" / "ours_unseen_cv.yaml"), n_trials=2)
    options = dataclasses.replace(options, overrides=("arch=rn50", "method.adapter.steps=20"))
    result = run_study(spec, options, out=lambda line: None)
    _, trials = sweep_runs(tracking_uri, "ours_unseen_cv")
    by_number = {int(r.data.tags["sweep.trial"]): r for r in trials}
    assert len(by_number) == 2
    for trial in result.study.trials:
        run = by_number[trial.number]
        assert (run.data.params["selection"], run.data.params["labels"]) == ("cv_category", "mixed")
        assert float(run.data.params["labels.housekeep_weight"]) == pytest.approx(trial.params["labels.housekeep_weight"])
        assert trial.value == run.data.metrics["best_val_cv_mAP"]


def test_a_cv_sweep_refuses_a_run_selected_on_val(real_data, tracking_uri, options):
    spec = dataclasses.replace(load_spec(ROOT / "sweeps" / "prototypes_cv.yaml"), n_trials=1,
                               overrides=("method=prototypes", "selection=val", "arch=rn50"))
    with pytest.raises(SweepError, match="best_val_cv_mAP"):
        run_study(spec, dataclasses.replace(options, overrides=("method.adapter.steps=10",)), out=lambda line: None)
    (parent,), _ = sweep_runs(tracking_uri, "prototypes_cv")
    assert parent.info.status == "FAILED" and "cg.stopped" not in parent.data.tags  # not left RUNNING
