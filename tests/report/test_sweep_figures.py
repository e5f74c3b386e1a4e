"""The sweeps page's Optuna figures from a real MLflow store holding finished and pruned (KILLED) trials:
the in-memory study keeps the pruned trials with their per-epoch val mAP, and the figures draw them."""
import io
import warnings

import matplotlib
import mlflow
import optuna
from matplotlib import pyplot as plt
import pytest
from mlflow.tracking import MlflowClient
from optuna.distributions import FloatDistribution, IntDistribution
from optuna.trial import TrialState
from PIL import Image

from cg.report.__main__ import main
from cg.report.plots_sweep import contour_axes, contour_png, history_png
from cg.report.runs import load_runs, split_sweeps
from cg.report.sweep_study import optuna_study, pruned_runs, study_spec, swept
from cg.report.sweeps import trials_of
from cg.tracking.liveness import STOPPED_TAG
from tests.conftest import new_store
from tests.report.pages_store import cells, log_run, parent

SPEC = """name: tk
objective: best_val_mAP
params:
  loss.temperature: {type: float, low: 0.01, high: 1.0, log: true}
  sampling.k: {type: int, low: 2, high: 64}
"""
FINISHED = {0: ("0.05", "8", 0.50), 1: ("0.2", "30", 0.62), 3: ("0.5", "12", 0.58), 5: ("0.1", "40", 0.66)}
PRUNED = {2: ("0.9", "60", {0: 0.10, 5: 0.20, 10: 0.25}), 4: ("0.02", "3", {0: 0.30, 5: 0.28})}


def trial_run(client, exp, study, number, t, k, status, metrics=None, history=None, study_name="tk", tags=()):
    tags = {"mlflow.parentRunId": study, "cg.role": "trial", "sweep.study": study_name, "sweep.trial": str(number),
            "cg.command": "python -m cg.sweep", "cg.commit": "abc123", **dict(tags)}
    run_id = client.create_run(exp, tags=tags).info.run_id
    for key, value in {"loss.temperature": t, "sampling.k": k, "sweep.study": study_name,
                       "sweep.trial": str(number), "seed": "0"}.items():
        client.log_param(run_id, key, value)
    for key, value in (metrics or {}).items():
        client.log_metric(run_id, key, value)
    for step, value in (history or {}).items():
        client.log_metric(run_id, "val_mAP", value, step=step)
    client.set_terminated(run_id, status)


@pytest.fixture(scope="module")
def store(empty_store, tmp_path_factory):
    root = tmp_path_factory.mktemp("sweep")
    uri = new_store(empty_store, root / "mlflow.db")
    client = MlflowClient(uri)
    exp = client.create_experiment("clipgraphs", artifact_location=(root / "artifacts").as_uri())
    study = parent(client, exp, "python -m cg.sweep sweeps/tk.yaml", role="sweep")
    client.log_text(study, SPEC, "sweep.yaml")
    for number, (t, k, val) in FINISHED.items():
        trial_run(client, exp, study, number, t, k, "FINISHED", {"best_val_mAP": val, "test_mAP": val - 0.1,
                                                                 "val_mAP": val})
    for number, (t, k, history) in PRUNED.items():
        trial_run(client, exp, study, number, t, k, "KILLED", history=history)
    # another study's pruned trial, a killed run of a trial that then finished, and a trial the user stopped
    # with Ctrl-C (KILLED too, Optuna's FAIL): none is pruned here
    trial_run(client, exp, study, 7, "0.3", "5", "KILLED", history={0: 0.9}, study_name="other")
    trial_run(client, exp, study, 1, "0.2", "30", "KILLED", history={0: 0.05})
    trial_run(client, exp, study, 6, "0.4", "9", "KILLED", history={0: 0.3}, tags={STOPPED_TAG: "interrupted"})
    log_run(client, exp, {"method": "zero_shot", "seed": "0"}, {"test_mAP": 0.4})
    return root, uri


def rebuilt(uri, with_pruned=True):
    _, trials = split_sweeps(load_runs(uri, "clipgraphs"))
    runs = trials_of(trials, "tk")
    spec, pruned = study_spec(runs), pruned_runs(runs, "tk")
    return optuna_study(runs, pruned if with_pruned else pruned.iloc[0:0], spec, swept(runs, spec))


def test_the_rebuilt_study_holds_the_pruned_trials_with_their_reports(store):
    study = rebuilt(store[1])
    states = {t.number: t.state for t in study.trials}
    assert [n for n, s in states.items() if s == TrialState.PRUNED] == sorted(PRUNED)
    assert [n for n, s in states.items() if s == TrialState.COMPLETE] == sorted(FINISHED)
    assert len(study.trials) == 6  # numbers 0..5 as in the real study; 7 is another study's
    for number, (t, k, history) in PRUNED.items():
        trial = study.trials[number]
        assert trial.intermediate_values == history
        assert trial.value == history[max(history)]  # Optuna keeps a pruned trial's last report as its value
        assert trial.params == {"loss.temperature": float(t), "sampling.k": int(k)}
    assert study.trials[5].value == FINISHED[5][2] and study.best_trial.number == 5
    assert study.trials[0].distributions == {"loss.temperature": FloatDistribution(0.01, 1.0, log=True),
                                             "sampling.k": IntDistribution(2, 64)}  # from sweep.yaml


def test_without_a_readable_spec_the_observed_ranges_are_the_distributions(store):
    mlflow.set_tracking_uri(store[1])
    _, trials = split_sweeps(load_runs(store[1], "clipgraphs"))
    runs = trials_of(trials, "tk")
    study = optuna_study(runs, pruned_runs(runs, "tk"), {}, swept(runs, {}))
    assert study.trials[0].distributions == {"loss.temperature": FloatDistribution(0.02, 0.9),
                                             "sampling.k": IntDistribution(3, 60)}
    assert len(study.get_trials(states=(TrialState.PRUNED,))) == len(PRUNED)


def test_the_pruned_trials_change_both_figures_and_optuna_leaves_no_trace(store):
    before = dict(matplotlib.rcParams)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        full, complete = rebuilt(store[1]), rebuilt(store[1], with_pruned=False)
        pair = ("loss.temperature", "sampling.k")
        drawn = [history_png(full, "best_val_mAP", "t"), contour_png(full, pair, "best_val_mAP", "t")]
        without = [history_png(complete, "best_val_mAP", "t"), contour_png(complete, pair, "best_val_mAP", "t")]
    assert not [w for w in caught if issubclass(w.category, optuna.exceptions.ExperimentalWarning)]
    assert dict(matplotlib.rcParams) == before  # Optuna's ggplot style stayed inside the figure
    assert all(png.startswith(b"\x89PNG") for png in drawn)
    assert [Image.open(io.BytesIO(png)).size for png in drawn] == [(800, 420), (640, 500)]  # inches x 100 dpi
    assert drawn[0] != without[0] and drawn[1] != without[1]  # the pruned trials are drawn in both
    assert drawn == [history_png(full, "best_val_mAP", "t"), contour_png(full, pair, "best_val_mAP", "t")]


def test_the_page_embeds_both_figures_and_counts_the_pruned_trials(store):
    root, uri = store
    for out in ("a", "b"):
        main(["--out", str(root / out), "--tracking-uri", uri])
    page = (root / "a" / "sweeps.md").read_text()
    got = dict(zip(cells(page, "study"), cells(page, "tk")))
    assert got["finished trials"] == "4" and got["pruned trials"] == "2" and got["best trial"] == "5"
    assert got["best params"] == "`loss.temperature=0.1`, `sampling.k=40`"
    for kind in ("history", "contour"):
        name = f"sweep_tk_{kind}.png"
        assert f"![tk: {kind}]({name})" in page and f"[{name}]({name})" in got["figures"]
        assert (root / "a" / name).read_bytes() == (root / "b" / name).read_bytes()
    assert "the 2 pruned trials as grey crosses" in page
    assert "- `python -m cg.sweep sweeps/tk.yaml`: parent run, 4 of its runs used here" in page
    assert "| other " not in page  # the other study has no finished trial, so no row of its own


def test_the_contour_widens_its_axes_to_the_pruned_trials_outside_the_complete_ones(store):
    study = rebuilt(store[1])
    with matplotlib.rc_context(), warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        ax = contour_axes(study, ("sampling.k", "loss.temperature"), "best_val_mAP", "t")
        try:  # x: loss.temperature (log), y: sampling.k, as Optuna sorts them
            (low_x, high_x), (low_y, high_y) = ax.get_xlim(), ax.get_ylim()
            pruned = ax.collections[-1].get_offsets()
            assert sorted(map(tuple, pruned.tolist())) == [(0.02, 3.0), (0.9, 60.0)]
            assert ax.get_xscale() == "log" and low_x < 0.02 and high_x > 0.9 and low_y < 3 and high_y > 60
            assert ax.get_title() == "t" and "pruned" in [t.get_text() for t in ax.get_legend().get_texts()]
        finally:
            plt.close(ax.figure)
