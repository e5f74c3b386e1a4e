"""The shipped CV sweeps: their objective is the cross-validation score over train and val objects."""
from __future__ import annotations

import dataclasses

import pytest

from cg.sweep import load_spec, run_study
from cg.sweep.compose import check_space
from cg.sweep.trial import SweepError
from tests.conftest import ROOT
from tests.sweep.conftest import sweep_runs


@pytest.mark.parametrize("name", ["prototypes_cv", "room_nodes_cv"])
def test_the_cv_sweeps_compose_at_every_bound(name):
    spec = load_spec(ROOT / "sweeps" / f"{name}.yaml")
    assert spec.objective == "best_val_cv_mAP" and "selection=cv" in spec.overrides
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


def test_a_cv_sweep_refuses_a_run_selected_on_val(real_data, tracking_uri, options):
    spec = dataclasses.replace(load_spec(ROOT / "sweeps" / "prototypes_cv.yaml"), n_trials=1,
                               overrides=("method=prototypes", "selection=val", "arch=rn50"))
    with pytest.raises(SweepError, match="best_val_cv_mAP"):
        run_study(spec, dataclasses.replace(options, overrides=("method.adapter.steps=10",)), out=lambda line: None)
