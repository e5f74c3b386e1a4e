"""Hydra callback that groups a multirun's jobs under one MLflow parent run."""
from __future__ import annotations

import os
import sys

from hydra.experimental.callback import Callback
from mlflow.tracking import MlflowClient
from omegaconf import DictConfig

from cg.tracking.mlflow_run import COMMIT_ENV, PARENT_RUN_ENV, git_commit
from cg.tracking.store import open_store


class ParentRunCallback(Callback):
    """Opens a parent run when a multirun starts and closes it when the multirun ends.

    Jobs find the parent, and the commit it records, through environment variables, which also reach
    the worker processes of a parallel launcher (they are started after this hook runs): two git
    subprocesses per job (~10 ms) were a visible share of a short grid job.
    """

    def __init__(self) -> None:
        self.run_id: str | None = None

    def on_multirun_start(self, config: DictConfig, **kwargs) -> None:
        client, experiment_id = open_store(config.tracking.uri, config.tracking.experiment)
        command = "python -m cg.run " + " ".join(sys.argv[1:])
        tags = {"cg.role": "parent", "cg.command": command, "cg.commit": git_commit()}
        run = client.create_run(experiment_id, tags=tags, run_name="multirun " + " ".join(sys.argv[1:]))
        self.run_id = run.info.run_id
        os.environ[PARENT_RUN_ENV], os.environ[COMMIT_ENV] = self.run_id, tags["cg.commit"]

    def on_multirun_end(self, config: DictConfig, **kwargs) -> None:
        if self.run_id is not None:
            MlflowClient(tracking_uri=config.tracking.uri).set_terminated(self.run_id, "FINISHED")
            os.environ.pop(PARENT_RUN_ENV, None)
            os.environ.pop(COMMIT_ENV, None)
