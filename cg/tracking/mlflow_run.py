"""Open an MLflow run for one composed config, log everything about it, and close it with the right status.

Runs go through ``MlflowClient`` with explicit run ids, so no process-wide "active run" is involved
and a failure anywhere marks the run FAILED before the exception travels on.
"""
from __future__ import annotations

import getpass
import os
import subprocess
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import mlflow
import pandas as pd
import torch
from mlflow.entities import Metric, Param, RunTag
from mlflow.tracking import MlflowClient
from omegaconf import DictConfig, OmegaConf

from cg.config import default_choices
from cg.tracking.callbacks import COMMIT_ENV, PARENT_RUN_ENV
from cg.tracking.liveness import STOPPED_TAG, process_tags
from cg.tracking.machine import machine_tags
from cg.tracking.params import run_name, run_params
from cg.tracking.store import open_store, shown

_BATCH = 100  # MLflow's limit of params per log_batch call

MetricsListener = Callable[[dict[str, float], int], None]


class RunStopped(Exception):
    """Raised (by a metrics listener, e.g. a sweep's pruner) to stop a run on purpose: it ends KILLED, not FAILED."""


@dataclass(frozen=True)
class RunContext:
    """What a driver of many runs (a sweep) adds to each: tags (they win over the defaults, so
    ``mlflow.parentRunId`` and ``cg.role`` can be set), extra params, and a listener that sees every
    logged metrics dict with its step after it is written."""

    tags: dict[str, str] = field(default_factory=dict)
    params: dict[str, object] = field(default_factory=dict)
    on_metrics: MetricsListener | None = None
    name: str | None = None  # instead of the name the config gives (a sweep trial: study#number)


class Tracker:
    """Writes to one MLflow run.

    Metrics are written in batches at most ``FLUSH_SECONDS`` apart (and when the run ends): one sqlite
    write per epoch cost more than the epoch itself. ``mlflow ui`` still sees a run move every second.
    """

    FLUSH_SECONDS = 1.0

    def __init__(self, client: MlflowClient, run_id: str, on_metrics: MetricsListener | None = None, name: str = "",
                 experiment_id: str = ""):
        self.client, self.run_id, self.on_metrics, self.name = client, run_id, on_metrics, name
        self.experiment_id = experiment_id
        self.pending: list[Metric] = []
        self.flushed_at = time.monotonic()

    def log_metrics(self, values: dict[str, float], step: int | None = None) -> None:
        now = mlflow.utils.time.get_current_time_millis()
        self.pending += [Metric(k, float(v), now, step or 0) for k, v in values.items()]
        if time.monotonic() - self.flushed_at >= self.FLUSH_SECONDS:
            self.flush()
        if self.on_metrics is not None:
            self.on_metrics(values, step or 0)

    def flush(self) -> None:
        """Write the pending metrics (MLflow takes up to 1000 per batch)."""
        for start in range(0, len(self.pending), 1000):
            self.client.log_batch(self.run_id, metrics=self.pending[start:start + 1000])
        self.pending, self.flushed_at = [], time.monotonic()

    def log_params(self, values: dict[str, object]) -> None:
        params = [Param(k, str(v)[:6000]) for k, v in values.items()]
        for start in range(0, len(params), _BATCH):
            self.client.log_batch(self.run_id, params=params[start:start + _BATCH])

    def set_tags(self, values: dict[str, object]) -> None:
        """Constants of the run (counts, provenance): tags, one write for all of them."""
        tags = [RunTag(key, str(value)[:5000]) for key, value in values.items()]
        for start in range(0, len(tags), _BATCH):
            self.client.log_batch(self.run_id, tags=tags[start:start + _BATCH])

    def log_text(self, text: str, path: str) -> None:
        self.client.log_text(self.run_id, text, path)

    def log_table(self, frame: pd.DataFrame, path: str, index: bool = False) -> None:
        self.log_text(frame.to_csv(index=index), path)

    def log_figure(self, figure, path: str) -> None:
        self.client.log_figure(self.run_id, figure, path)

    def log_file(self, path: Path, artifact_dir: str | None = None) -> None:
        self.client.log_artifact(self.run_id, str(path), artifact_dir)

    def log_dir(self, path: Path, artifact_dir: str | None) -> None:
        self.client.log_artifacts(self.run_id, str(path), artifact_dir)

    def artifact_dir(self) -> tempfile.TemporaryDirectory:
        """A scratch folder for files that are written first and logged after."""
        return tempfile.TemporaryDirectory(prefix="cg-artifacts-")


def run_tags(role: str, command: str, commit: str, source: str = "cg.run") -> dict[str, str]:
    """What every run of ours says about where it came from: its role (``job``, ``parent``, ``trial``,
    ``sweep``), the command and commit, the machine, and what ``mlflow ui`` shows as its Source, User and
    Git Commit (MLflow's fluent API would set those; ``source`` is the entry point). Outside a git checkout
    (``commit`` is ``unknown``) there is no ``mlflow.source.git.commit``. A password in the command (a
    ``tracking.uri`` of a database) is kept out: everyone who reads the store reads its tags."""
    tags = {"cg.role": role, "cg.command": shown(command), "cg.commit": commit, "mlflow.source.name": source,
            "mlflow.source.type": "LOCAL", "mlflow.user": getpass.getuser(), **machine_tags()}
    if commit != "unknown":
        tags["mlflow.source.git.commit"] = commit.removesuffix("-dirty")
    return tags


def git_commit(cwd: Path = Path(__file__).resolve().parent) -> str:
    """The commit (with ``-dirty`` when it has changes) of the checkout ``cwd`` is in, by default the one this
    code runs from (not the folder the command runs in: that may be another project's), or ``unknown``
    outside git."""
    try:
        run = lambda *a: subprocess.run(["git", *a], cwd=cwd, capture_output=True, text=True, check=True).stdout
        commit = run("rev-parse", "HEAD").strip()
        return commit + ("-dirty" if run("status", "--porcelain", "--untracked-files=no").strip() else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def config_text(cfg: DictConfig) -> str:
    """``cfg`` resolved, as YAML, each password as ``***``: what a run records of its config."""
    return shown(OmegaConf.to_yaml(cfg, resolve=True))


def log_hydra_dir(tracker: Tracker, hydra_dir: Path) -> None:
    """Log Hydra's job files (``config.yaml``, ``hydra.yaml``, ``overrides.yaml``) under ``hydra/``, each
    password in them as ``***`` (:func:`~cg.tracking.store.shown`); the folder as it is when none holds one."""
    files = {path.name: path.read_text() for path in sorted(hydra_dir.iterdir()) if path.is_file()}
    if all(shown(text) == text for text in files.values()):
        tracker.log_dir(hydra_dir, "hydra")
        return
    for name, text in files.items():
        tracker.log_text(shown(text), f"hydra/{name}")


@contextmanager
def tracked_run(cfg: DictConfig, choices: dict[str, str], command: str, hydra_dir: Path | None = None,
                context: RunContext | None = None) -> Iterator[Tracker]:
    """Start a run for ``cfg``, log its params and config, yield a ``Tracker``, end it FINISHED, KILLED
    (``RunStopped``, or interrupted: then tagged ``cg.stopped=interrupted``) or FAILED.

    ``choices`` maps each config group to its chosen option (logged as params under the group name).
    """
    context = context or RunContext()
    mlflow.set_tracking_uri(cfg.tracking.uri)  # artifact helpers used inside the run (log_figure) read it
    client, experiment_id = open_store(cfg.tracking.uri, cfg.tracking.experiment)
    # cg.threads: parallel launchers cap each worker's threads; the tag shows what a job really had
    commit = os.environ.get(COMMIT_ENV) or git_commit()
    tags = {**run_tags("job", command, commit), "cg.threads": str(torch.get_num_threads()), **process_tags()}
    if os.environ.get(PARENT_RUN_ENV):
        tags["mlflow.parentRunId"] = os.environ[PARENT_RUN_ENV]
    tags.update(context.tags)
    name = context.name or run_name(cfg, choices, default_choices())
    run = client.create_run(experiment_id, tags=tags, run_name=name)
    tracker = Tracker(client, run.info.run_id, context.on_metrics, run.info.run_name, experiment_id)
    try:
        tracker.log_params({**run_params(cfg, choices), **context.params})
        tracker.log_text(config_text(cfg), "config.yaml")
        if hydra_dir is not None and hydra_dir.is_dir():
            log_hydra_dir(tracker, hydra_dir)
        yield tracker
        status = "FINISHED"
    except RunStopped:
        status = "KILLED"
        raise
    except KeyboardInterrupt:  # the user stopped it (Ctrl-C): KILLED as MLflow means it, told from a pruned trial
        status = "KILLED"
        tracker.client.set_tag(tracker.run_id, STOPPED_TAG, "interrupted")
        raise
    except BaseException:
        status = "FAILED"
        raise
    finally:
        tracker.flush()  # metrics still batched are written whatever the outcome
        client.set_terminated(run.info.run_id, status)

