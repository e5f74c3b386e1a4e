"""The study's MLflow parent run: one per study, its id kept in the study itself so every worker and
every resume nests its trials under the same run (tag ``sweep.study`` finds it in the MLflow UI). Its
``cg.process`` names the worker that last started a trial, so a study whose workers all died ends FAILED
as any dead run does.

Workers on several machines share nothing but the study's database and the tracking store, so the id is
recorded there atomically: each worker that finds none creates a candidate run and offers it; the
database keeps the first offer (a unique row per study and key), and the others delete their candidate
and adopt the winner.
"""
from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass

from hydra.core.override_parser.overrides_parser import OverridesParser
from mlflow.exceptions import MlflowException
from mlflow.tracking import MlflowClient
from optuna.storages import RDBStorage
from optuna.storages._rdb.models import StudyUserAttributeModel  # the table behind study.user_attrs
from optuna.study import Study
from optuna.trial import FrozenTrial, TrialState
from sqlalchemy import select
from sqlalchemy.exc import IntegrityError

from cg.sweep.search import live_trials
from cg.sweep.spec import SweepSpec
from cg.tracking.liveness import FAILURE_TAG, PROCESS_TAG, STOPPED_TAG, process_tags
from cg.tracking.mlflow_run import Tracker, git_commit, run_tags
from cg.tracking.store import open_store, shown

PARENT_ATTR = "mlflow_parent_run_id"
RACE_LOST = ("UNIQUE constraint failed", "duplicate key value", "Duplicate entry")  # sqlite, PostgreSQL, MySQL
SHARED_TRIES = 3


@dataclass(frozen=True)
class Tracking:
    """Where a study's runs go."""

    client: MlflowClient
    experiment_id: str

    @classmethod
    def open(cls, uri: str, experiment: str) -> Tracking:
        """Connect (creating the store's tables and the experiment if needed: hold the study lock)."""
        return cls(*open_store(uri, experiment))

    def parent_run(self, study: Study, storage: RDBStorage, spec: SweepSpec, command: str,
                   base: tuple[str, ...]) -> str:
        """The parent named by the study, reopened; or a new one recorded in the study (``storage``), or the
        one another worker recorded first. A new one logs the study's definition (``study_params``, with the
        fixed overrides ``base``) and the search-space file."""
        recorded = study.user_attrs.get(PARENT_ATTR)
        if recorded and self._exists(recorded):
            self.hold_parent(recorded)
            return recorded
        tags = {**run_tags("sweep", command, git_commit(), source="cg.sweep"), "sweep.study": study.study_name,
                **process_tags()}
        run_id = self.client.create_run(self.experiment_id, tags=tags, run_name=f"sweep {study.study_name}").info.run_id
        winner = replace_attr(storage, study.study_name, PARENT_ATTR, recorded, run_id)
        if winner != run_id:  # another worker's parent was recorded first
            self.client.delete_run(run_id)
            return winner
        Tracker(self.client, run_id).log_params(study_params(spec, study.study_name, base))
        self.client.log_text(run_id, spec.path.read_text(), "sweep.yaml")
        return run_id

    def hold_parent(self, run_id: str) -> None:
        """Make this worker the parent's writer (``cg.process``, what the store's reaping reads) and the parent
        RUNNING again, without the tags of an earlier ending: a Ctrl-C's, or the reaping's when the worker
        recorded before died (SIGKILL) while this one lived. Each worker calls it before each trial, so it
        writes only what changed (one read for a study's lone worker)."""
        run, mine = self.client.get_run(run_id), process_tags()[PROCESS_TAG]
        if run.data.tags.get(PROCESS_TAG) != mine:  # first: no reaping between the status and the writer
            self._shared(self.client.set_tag, run_id, PROCESS_TAG, mine)
        if run.info.status != "RUNNING":
            self.client.update_run(run_id, status="RUNNING")
        self._drop_endings(run_id, run.data.tags)

    def fail_trial_runs(self, study_name: str, number: int) -> None:
        """Mark FAILED what a killed process left RUNNING for trial ``number``."""
        query = (f"tags.`sweep.study` = '{study_name}' and tags.`sweep.trial` = '{number}' "
                 "and attributes.status = 'RUNNING'")
        for run in self.client.search_runs([self.experiment_id], query):
            self.client.set_terminated(run.info.run_id, "FAILED")

    def close_parent(self, run_id: str, study: Study, best: FrozenTrial, objective: str) -> None:
        """Record the best trial and its values (tags ``sweep.best.<key>``) and the trial counts per state
        (``n_complete``, ``n_pruned``, ``n_fail``) on the parent and end it FINISHED (a later, larger
        --n-trials reopens it)."""
        # tags, not params: a resumed study may find a better trial, and MLflow never changes a param
        self._shared(self.client.set_tag, run_id, "sweep.best_trial", str(best.number))
        for key, value in best.params.items():
            self._shared(self.client.set_tag, run_id, f"sweep.best.{key}", str(value))
        self._shared(self.client.log_metric, run_id, objective, best.value)
        for state in (TrialState.COMPLETE, TrialState.PRUNED, TrialState.FAIL):
            count = len(study.get_trials(deepcopy=False, states=(state,)))
            self._shared(self.client.log_metric, run_id, f"n_{state.name.lower()}", count)
        self._drop_endings(run_id, self.client.get_run(run_id).data.tags)  # a worker dead since this one's last trial
        self.client.set_terminated(run_id, "FINISHED")

    def stop_parent(self, run_id: str, study: Study, interrupted: bool) -> None:
        """End the parent of a worker that stopped before the study's count: KILLED (tagged interrupted) after
        Ctrl-C, FAILED after an error; left RUNNING while another worker's trial runs (that worker ends it).
        A resume reopens it."""
        if live_trials(study):
            return
        if interrupted:
            self._shared(self.client.set_tag, run_id, STOPPED_TAG, "interrupted")
        self.client.set_terminated(run_id, "KILLED" if interrupted else "FAILED")

    def _drop_endings(self, run_id: str, tags: dict[str, str]) -> None:
        for stale in {STOPPED_TAG, FAILURE_TAG} & set(tags):
            try:
                self.client.delete_tag(run_id, stale)
            except MlflowException as error:
                if error.error_code != "RESOURCE_DOES_NOT_EXIST":  # else another worker dropped it first
                    raise

    def _shared(self, write: Callable[..., object], *args: object) -> None:
        """One write to the parent, which every worker writes: MLflow looks a tag (or a latest metric) up,
        then inserts it, so of two workers writing one key at once the later insert fails on the unique key.
        Written again, it finds the row and updates it."""
        for attempt in range(SHARED_TRIES):
            try:
                write(*args)
                return
            except MlflowException as error:
                if attempt == SHARED_TRIES - 1 or not any(words in str(error) for words in RACE_LOST):
                    raise

    def _exists(self, run_id: str) -> bool:
        try:
            return self.client.get_run(run_id).info.lifecycle_stage == "active"
        except MlflowException:
            return False


def study_params(spec: SweepSpec, name: str, base: tuple[str, ...]) -> dict[str, object]:
    """What defines a study, as its parent run's params: its name, objective and direction, the file's
    ``n_trials``, the sampler and pruner (``sampler.name``, ``sampler.seed``, ...), each searched key's
    distribution (``space.loss.temperature``: ``float[0.01,1] log``) and each fixed override as written
    (``fixed.train.epochs``: ``100``; the file's, then the command line's, which win; a password as ``***``)."""
    params = {"study": name, "objective": spec.objective, "direction": spec.direction, "n_trials": spec.n_trials}
    params |= {f"sampler.{key}": value for key, value in spec.sampler.items()}
    params |= {f"pruner.{key}": value for key, value in spec.pruner.items()}
    params |= {f"space.{param.key}": param.describe() for param in spec.params}
    for item in OverridesParser.create().parse_overrides(list(base)):
        params[f"fixed.{item.key_or_group}"] = shown(item.input_line.partition("=")[2])
    return params


def replace_attr(storage: RDBStorage, study_name: str, key: str, expected: str | None, value: str) -> str:
    """Set the study's user attribute ``key`` to ``value`` only if it still holds ``expected`` (None: the
    study has no such attribute), as one statement of the study's database; returns what ``key`` holds
    after it: ``value`` when this call won, what another process wrote first when it lost."""
    table = StudyUserAttributeModel.__table__
    study_id = storage.get_study_id_from_name(study_name)
    row = (table.c.study_id == study_id) & (table.c.key == key)
    try:
        with storage.engine.begin() as connection:
            if expected is None:  # the (study_id, key) pair is unique: a second insert fails
                connection.execute(table.insert().values(study_id=study_id, key=key, value_json=json.dumps(value)))
            else:  # the row's lock orders concurrent updates; the later one finds the value changed
                connection.execute(table.update().where(row & (table.c.value_json == json.dumps(expected)))
                                   .values(value_json=json.dumps(value)))
    except IntegrityError:  # another process inserted its value first
        pass
    with storage.engine.connect() as connection:
        return json.loads(connection.execute(select(table.c.value_json).where(row)).scalar_one())
