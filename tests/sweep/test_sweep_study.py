"""Real studies on the real data: pruning, the best config, a killed worker resumed, two workers on one study."""
from __future__ import annotations

import dataclasses
import signal
from collections import Counter

import optuna
import pytest
from mlflow.exceptions import MlflowException
from mlflow.tracking import MlflowClient
from optuna.trial import TrialState

import cg.sweep.study
from cg.sweep.__main__ import main
from cg.sweep.parent import Tracking
from cg.sweep.spec import load_spec
from cg.sweep.study import _optimize, _Progress, run_study
from cg.sweep.trial import Objective
from cg.tracking.liveness import FAILURE_TAG, PROCESS_TAG, STOPPED_TAG, process_tags
from cg.tracking.store import open_store
from tests.cli import User, one_line_error
from tests.conftest import compose_config
from tests.services import free_port
from tests.sweep.conftest import counted_runs, start_worker, sweep_runs, trial_states, wait_for

COUNTED = {"COMPLETE", "PRUNED"}


def test_a_sweep_feeds_the_pruner_nests_its_runs_and_prints_the_best_config_last(real_data, tracking_uri, tiny_spec,
                                                                                 options, tmp_path, capsys):
    argv = [str(tiny_spec), "--dir", str(options.directory)]
    assert main(argv) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    path = options.directory / "experiment" / "sweep_best_tiny.yaml"
    assert lines[-1] == str(path) and lines[-2].startswith("best best_val_mAP ")
    assert sum(line.startswith("[") for line in lines) == 4  # a progress line per trial

    study = optuna.load_study(study_name="tiny", storage=f"sqlite:///{options.directory / 'optuna.db'}")
    assert {t.state for t in study.trials} <= {TrialState.PRUNED, TrialState.COMPLETE} and len(study.trials) == 4
    (parent,), trials = sweep_runs(tracking_uri, "tiny")
    assert counted_runs(trials) == Counter(range(4))
    by_number = {int(r.data.tags["sweep.trial"]): r for r in trials}
    for trial in study.trials:
        run = by_number[trial.number]
        assert run.data.tags["mlflow.parentRunId"] == parent.info.run_id
        assert run.data.params["sweep.study"] == "tiny" and run.data.params["sweep.trial"] == str(trial.number)
        assert float(run.data.params["loss.temperature"]) == pytest.approx(trial.params["loss.temperature"])
        assert run.data.params["sampling.k"] == str(trial.params["sampling.k"])
        # the pruner was fed every logged val mAP, at its epoch, and nothing else
        val = MlflowClient(tracking_uri).get_metric_history(run.info.run_id, "val_mAP")
        assert sorted((m.step, m.value) for m in val) == sorted(trial.intermediate_values.items())
        if trial.state == TrialState.PRUNED:
            assert run.info.status == "KILLED" and "test_mAP" not in run.data.metrics and max(trial.intermediate_values) < 6
        else:  # the objective is the run's validation metric, never its test one
            assert run.info.status == "FINISHED" and trial.value == run.data.metrics["best_val_mAP"]
            assert sorted(trial.intermediate_values) == [0, 2, 4, 6]
    # the best trial is the finished run with the best val mAP, as MLflow recorded it
    finished = [r for r in trials if r.info.status == "FINISHED"]
    best_run = max(finished, key=lambda r: (r.data.metrics["best_val_mAP"], -int(r.data.tags["sweep.trial"])))
    assert study.best_trial.number == int(best_run.data.tags["sweep.trial"])
    assert parent.info.status == "FINISHED" and parent.data.tags["sweep.best_trial"] == best_run.data.tags["sweep.trial"]
    assert parent.data.metrics["best_val_mAP"] == best_run.data.metrics["best_val_mAP"]

    assert f"'hydra.searchpath=[file://{options.directory}]' +experiment=sweep_best_tiny" in path.read_text()
    cfg = compose_config(["+experiment=sweep_best_tiny", f"hydra.searchpath=[file://{options.directory}]"], tmp_path,
                         quick=False)
    assert cfg.loss.temperature == pytest.approx(float(best_run.data.params["loss.temperature"]))
    assert cfg.sampling.k == int(best_run.data.params["sampling.k"]) and cfg.train.epochs == 6


def test_export_also_writes_the_best_config_into_conf_experiment(real_data, tracking_uri, tiny_spec, options,
                                                                  tmp_path, monkeypatch, capsys):
    conf = tmp_path / "conf"  # the project's conf/ stays untouched: the export goes to a stand-in
    monkeypatch.setattr(cg.sweep.study, "CONF", conf)
    assert main([str(tiny_spec), "--dir", str(options.directory), "--n-trials", "2", "--export"]) == 0
    exported, own = conf / "experiment" / "best_tiny.yaml", options.directory / "experiment" / "sweep_best_tiny.yaml"
    assert capsys.readouterr().out.strip().splitlines()[-1] == str(exported)
    assert "# Rerun: python -m cg.run +experiment=best_tiny\n" in exported.read_text()
    body = lambda path: [line for line in path.read_text().splitlines() if not line.startswith("#")]
    assert own.is_file() and body(exported) == body(own)  # the same best config, found from conf/ itself


def test_a_pruned_trial_ends_killed_at_the_report_that_pruned_it(real_data, tracking_uri, tiny_spec, options):
    """A pruner that prunes every value below 1.1 stops the trial at its first report (epoch 0), whatever it learns."""
    spec = load_spec(tiny_spec)
    options.directory.mkdir(parents=True, exist_ok=True)
    storage = optuna.storages.RDBStorage(f"sqlite:///{options.directory / 'optuna.db'}")
    study = optuna.create_study(study_name="always", direction="maximize", sampler=optuna.samplers.RandomSampler(seed=0),
                                pruner=optuna.pruners.ThresholdPruner(lower=1.1), storage=storage)
    tracking = Tracking.open(tracking_uri, "clipgraphs")
    parent = tracking.parent_run(study, storage, spec, "test", spec.overrides)
    tracking.client.set_terminated(parent, "FAILED")  # as the reaping leaves it when its recorded worker died
    study.optimize(Objective(spec, spec.overrides, tracking, parent, options.directory, 1), n_trials=1)
    assert tracking.client.get_run(parent).info.status == "RUNNING"  # the worker of a trial holds it again
    (trial,) = study.trials
    assert trial.state == TrialState.PRUNED and list(trial.intermediate_values) == [0]
    (_,), (run,) = sweep_runs(tracking_uri, "always")
    assert run.info.status == "KILLED" and run.data.tags["mlflow.parentRunId"] == parent
    val = MlflowClient(tracking_uri).get_metric_history(run.info.run_id, "val_mAP")
    assert [(m.step, m.value) for m in val] == [(0, trial.intermediate_values[0])]
    assert not {"train_loss", "test_mAP", "best_val_mAP"} & set(run.data.metrics)  # stopped before any training step


def test_a_killed_study_resumes_to_the_full_count_without_duplicates(real_data, tracking_uri, tiny_spec, options):
    worker = start_worker(tiny_spec, options, n_trials=20)
    # kill it while it trains, after two trials were counted (val mAP reported at epochs 0 and 2 of 6):
    # its MLflow run and its trial stay RUNNING
    training = lambda: any(s == "RUNNING" and 0 < v <= 2 for _, s, v in trial_states(options.directory))
    wait_for(lambda: _counted(options) >= 2 and training(), worker)
    worker.send_signal(signal.SIGKILL)
    worker.wait(timeout=30)
    (killed,) = [n for n, s, _ in trial_states(options.directory) if s == "RUNNING"]
    # RUNNING; KILLED when the signal landed between a prune (the run ended) and Optuna's record of it
    assert {r.info.status for r in sweep_runs(tracking_uri, "tiny")[1] if r.data.tags["sweep.trial"] == str(killed)} \
        in ({"RUNNING"}, {"KILLED"})

    open_store(tracking_uri, "clipgraphs")  # what any cg command on this host does first: it reaps dead runs
    (parent,), _ = sweep_runs(tracking_uri, "tiny")
    assert parent.info.status == "FAILED" and FAILURE_TAG in parent.data.tags  # its only worker died

    done_before = _counted(options)
    result = run_study(load_spec(tiny_spec), dataclasses.replace(options, n_trials=done_before + 2), out=lambda _: None)

    trials = result.study.trials
    assert sum(t.state.name in COUNTED for t in trials) == done_before + 2
    assert trials[killed].state == TrialState.FAIL
    retried = [t for t in trials if t.system_attrs.get("failed_trial") == killed]
    assert len(retried) == 1 and retried[0].params == trials[killed].params  # same values, tried again
    (parent,), runs = sweep_runs(tracking_uri, "tiny")
    assert parent.info.status == "FINISHED" and FAILURE_TAG not in parent.data.tags  # the resume finished it
    assert counted_runs(runs) == Counter(t.number for t in trials if t.state.name in COUNTED)
    assert {r.info.status for r in runs if r.data.tags["sweep.trial"] == str(killed)} == {"FAILED"}


def test_two_workers_share_one_study_without_losing_or_repeating_a_trial(real_data, tracking_uri, tiny_spec, options):
    worker = start_worker(tiny_spec, options, n_trials=6)
    wait_for(lambda: bool(trial_states(options.directory)), worker)  # it has opened the study
    result = run_study(load_spec(tiny_spec), dataclasses.replace(options, n_trials=6), out=lambda _: None)
    assert worker.wait(timeout=120) == 0, worker.stdout.read()

    trials = optuna.load_study(study_name="tiny", storage=f"sqlite:///{options.directory / 'optuna.db'}").trials
    counted = [t for t in trials if t.state.name in COUNTED]
    assert len(counted) == 6
    # a worker that asked in the same instant as another gives its trial up unrun (marked surplus)
    assert all(t.user_attrs.get("sweep.surplus") for t in trials if t.state.name not in COUNTED)
    assert len({t.user_attrs["sweep.worker"] for t in counted}) == 2
    parents, runs = sweep_runs(tracking_uri, "tiny")
    assert len(parents) == 1 and {r.data.tags["mlflow.parentRunId"] for r in runs} == {parents[0].info.run_id}
    assert counted_runs(runs) == Counter(t.number for t in counted) and len(runs) == 6
    finished = [r for r in runs if r.info.status == "FINISHED"]  # both workers' complete trials, as MLflow has them
    assert result.best.value == max(r.data.metrics["best_val_mAP"] for r in finished)


def _counted(options) -> int:
    return sum(s in COUNTED for _, s, _ in trial_states(options.directory))


def test_a_live_trial_failed_as_stale_by_another_worker_does_not_stop_this_one(tiny_spec, tmp_path):
    """Another worker's heartbeat check may fail a trial that is still running here (its beat came late):
    this worker's next report or tell then finds it FAIL; it says so and goes on to the study's count."""
    storage = optuna.storages.RDBStorage(f"sqlite:///{tmp_path / 'optuna.db'}")
    study = optuna.create_study(study_name="stale", direction="maximize", storage=storage)
    lines = []

    def objective(trial):
        if trial.number == 0:  # what the other worker's fail_stale_trials does to it
            storage.set_trial_state_values(trial._trial_id, TrialState.FAIL)
            trial.report(0.5, 0)
        return 0.7

    _optimize(study, objective, 1, _Progress(load_spec(tiny_spec), 1, lines.append), 1, lines.append)
    assert [t.state for t in study.trials] == [TrialState.FAIL, TrialState.COMPLETE]
    assert any("failed as stale by another" in line for line in lines)


def test_a_stopped_worker_ends_the_parent_failed_unless_another_worker_still_runs_a_trial(tracking_uri):
    tracking = Tracking.open(tracking_uri, "clipgraphs")
    parent = tracking.client.create_run(tracking.experiment_id).info.run_id
    study = optuna.create_study()
    elsewhere = study.ask()  # another worker's trial, still running
    tracking.stop_parent(parent, study, interrupted=False)
    assert tracking.client.get_run(parent).info.status == "RUNNING"
    study.tell(elsewhere, 0.5)
    tracking.stop_parent(parent, study, interrupted=False)
    run = tracking.client.get_run(parent)
    assert run.info.status == "FAILED" and STOPPED_TAG not in run.data.tags  # a fault, not a Ctrl-C


def test_holding_the_parent_makes_this_worker_its_writer_and_drops_an_earlier_ending(tracking_uri):
    tracking = Tracking.open(tracking_uri, "clipgraphs")
    ended = {PROCESS_TAG: "this-host boot 999999999 1", STOPPED_TAG: "interrupted", FAILURE_TAG: "process died"}
    parent = tracking.client.create_run(tracking.experiment_id, tags=ended).info.run_id
    tracking.client.set_terminated(parent, "FAILED")
    tracking.hold_parent(parent)
    run = tracking.client.get_run(parent)
    assert run.info.status == "RUNNING" and run.data.tags[PROCESS_TAG] == process_tags()[PROCESS_TAG]
    assert not {STOPPED_TAG, FAILURE_TAG} & set(run.data.tags)


class _Raced(MlflowClient):
    """Another worker writes each tag key first, between this worker's look-up and its insert (what the
    Postgres-backed server answered in CI), and drops each tag just before this worker does."""

    def set_tag(self, run_id, key, value, **kwargs):
        if key not in self.get_run(run_id).data.tags:
            super().set_tag(run_id, key, "the other worker's")
            raise MlflowException(f"BAD_REQUEST: (psycopg.errors.UniqueViolation) duplicate key value violates "
                                  f'unique constraint "tag_pk" DETAIL: Key (key, run_uuid)=({key}, {run_id}) already exists.')
        super().set_tag(run_id, key, value, **kwargs)

    def delete_tag(self, run_id, key):
        super().delete_tag(run_id, key)
        super().delete_tag(run_id, key)  # ours: MLflow says there is no such tag


def test_workers_writing_one_key_of_the_parent_at_once_both_succeed_and_a_real_fault_still_raises(tracking_uri):
    _, experiment = open_store(tracking_uri, "clipgraphs")
    tracking = Tracking(_Raced(tracking_uri), experiment)
    parent = tracking.client.create_run(experiment, tags={STOPPED_TAG: "interrupted"}).info.run_id
    tracking.hold_parent(parent)
    run = tracking.client.get_run(parent)
    assert run.data.tags[PROCESS_TAG] == process_tags()[PROCESS_TAG] and STOPPED_TAG not in run.data.tags
    with pytest.raises(MlflowException) as refused:  # a refusal, not a lost race: it still raises
        tracking._shared(tracking.client.set_tag, parent, "no such key!", "v")
    assert "UniqueViolation" not in str(refused.value)


def test_a_storage_where_nothing_answers_is_one_line_before_any_run(tmp_path):
    user = User(tmp_path)
    storage = f"postgresql://cg:secret@127.0.0.1:{free_port()}/cg"
    done = user.run(f"python -m cg.sweep sweeps/temperature_k.yaml --n-trials 1 --storage {storage}", expect=None)
    one_line_error(done, f"--storage {storage.replace(':secret@', ':***@')}: no store answers there (")
    assert "secret" not in done.stderr and not user.runs()  # the study never opened: no parent run
