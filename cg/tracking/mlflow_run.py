"""Open an MLflow run for one composed config, log everything about it, and close it with the right status.

Runs go through ``MlflowClient`` with explicit run ids, so no process-wide "active run" is involved
and a failure anywhere marks the run FAILED before the exception travels on.
"""
from __future__ import annotations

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
from mlflow.entities import Metric, Param
from mlflow.tracking import MlflowClient
from omegaconf import DictConfig, OmegaConf

from cg.tracking.store import open_store

PARENT_RUN_ENV = "CG_PARENT_RUN_ID"  # set by the multirun callback; a job's run nests under it
# set by the multirun callback too: the jobs of one multirun share its commit instead of asking git each
COMMIT_ENV = "CG_COMMIT"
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


class Tracker:
    """Writes to one MLflow run.

    Metrics are written in batches at most ``FLUSH_SECONDS`` apart (and when the run ends): one sqlite
    write per epoch cost more than the epoch itself. ``mlflow ui`` still sees a run move every second.
    """

    FLUSH_SECONDS = 1.0

    def __init__(self, client: MlflowClient, run_id: str, on_metrics: MetricsListener | None = None):
        self.client, self.run_id, self.on_metrics = client, run_id, on_metrics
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
        for key, value in values.items():
            self.client.set_tag(self.run_id, key, str(value))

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


def flatten(cfg: DictConfig) -> dict[str, object]:
    """The resolved config as ``{"dotted.key": value}``, lists kept whole."""
    flat: dict[str, object] = {}

    def walk(node, prefix: str) -> None:
        for key, value in node.items():
            name = f"{prefix}{key}"
            if isinstance(value, dict):
                walk(value, name + ".")
            else:
                flat[name] = value

    walk(OmegaConf.to_container(cfg, resolve=True), "")
    return flat


def git_commit(cwd: Path | None = None) -> str:
    """The checkout's commit (with ``-dirty`` when it has changes), or ``unknown`` outside git."""
    try:
        run = lambda *a: subprocess.run(["git", *a], cwd=cwd, capture_output=True, text=True, check=True).stdout
        commit = run("rev-parse", "HEAD").strip()
        return commit + ("-dirty" if run("status", "--porcelain", "--untracked-files=no").strip() else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


@contextmanager
def tracked_run(cfg: DictConfig, choices: dict[str, str], command: str, hydra_dir: Path | None = None,
                context: RunContext | None = None) -> Iterator[Tracker]:
    """Start a run for ``cfg``, log its params and config, yield a ``Tracker``, end it FINISHED, KILLED
    (``RunStopped``) or FAILED.

    ``choices`` maps each config group to its chosen option (logged as params under the group name).
    """
    context = context or RunContext()
    mlflow.set_tracking_uri(cfg.tracking.uri)  # artifact helpers used inside the run (log_figure) read it
    client, experiment_id = open_store(cfg.tracking.uri, cfg.tracking.experiment)
    # cg.threads: parallel launchers cap each worker's threads; the tag shows what a job really had
    commit = os.environ.get(COMMIT_ENV) or git_commit()
    tags = {"cg.command": command, "cg.commit": commit, "cg.role": "job", "cg.threads": str(torch.get_num_threads())}
    if os.environ.get(PARENT_RUN_ENV):
        tags["mlflow.parentRunId"] = os.environ[PARENT_RUN_ENV]
    tags.update(context.tags)
    name = "-".join(choices[g] for g in ("method", "encoder", "arch") if g in choices and _relevant(cfg, g))
    run = client.create_run(experiment_id, tags=tags, run_name=name or None)
    tracker = Tracker(client, run.info.run_id, context.on_metrics)
    try:
        tracker.log_params({**flatten(cfg), **choices, **context.params})
        tracker.log_text(OmegaConf.to_yaml(cfg, resolve=True), "config.yaml")
        if hydra_dir is not None and hydra_dir.is_dir():
            tracker.log_dir(hydra_dir, "hydra")
        yield tracker
        status = "FINISHED"
    except RunStopped:
        status = "KILLED"
        raise
    except BaseException:
        status = "FAILED"
        raise
    finally:
        tracker.flush()  # metrics still batched are written whatever the outcome
        client.set_terminated(run.info.run_id, status)


def _relevant(cfg: DictConfig, group: str) -> bool:
    """The run name shows the encoder only for baselines and the arch only for the others."""
    method = cfg.method.name
    return group == "method" or (group == "encoder") == (method == "baseline")
