"""The study's MLflow parent run: one per study, its id kept in the study itself so every worker and
every resume nests its trials under the same run (tag ``sweep.study`` finds it in the MLflow UI)."""
from __future__ import annotations

from dataclasses import dataclass

from mlflow.exceptions import MlflowException
from mlflow.tracking import MlflowClient
from optuna.study import Study
from optuna.trial import FrozenTrial, TrialState

from cg.sweep.spec import SweepSpec
from cg.tracking.mlflow_run import git_commit
from cg.tracking.store import open_store

PARENT_ATTR = "mlflow_parent_run_id"


@dataclass(frozen=True)
class Tracking:
    """Where a study's runs go."""

    client: MlflowClient
    experiment_id: str

    @classmethod
    def open(cls, uri: str, experiment: str) -> Tracking:
        """Connect (creating the store's tables and the experiment if needed: hold the study lock)."""
        return cls(*open_store(uri, experiment))

    def parent_run(self, study: Study, spec: SweepSpec, command: str) -> str:
        """The parent named by the study, reopened, or a new one recorded in the study."""
        run_id = study.user_attrs.get(PARENT_ATTR)
        if run_id and self._exists(run_id):
            self.client.update_run(run_id, status="RUNNING")
            return run_id
        tags = {"cg.role": "sweep", "sweep.study": study.study_name, "cg.command": command, "cg.commit": git_commit()}
        run_id = self.client.create_run(self.experiment_id, tags=tags, run_name=f"sweep {study.study_name}").info.run_id
        self.client.log_text(run_id, spec.path.read_text(), "sweep.yaml")
        study.set_user_attr(PARENT_ATTR, run_id)
        return run_id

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
        self.client.set_tag(run_id, "sweep.best_trial", str(best.number))
        for key, value in best.params.items():
            self.client.set_tag(run_id, f"sweep.best.{key}", str(value))
        self.client.log_metric(run_id, objective, best.value)
        for state in (TrialState.COMPLETE, TrialState.PRUNED, TrialState.FAIL):
            count = len(study.get_trials(deepcopy=False, states=(state,)))
            self.client.log_metric(run_id, f"n_{state.name.lower()}", count)
        self.client.set_terminated(run_id, "FINISHED")

    def _exists(self, run_id: str) -> bool:
        try:
            return self.client.get_run(run_id).info.lifecycle_stage == "active"
        except MlflowException:
            return False
