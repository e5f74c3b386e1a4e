"""Hydra callback that groups a multirun's jobs under one MLflow parent run and ends it with their outcome."""
from __future__ import annotations

import atexit
import os
import signal
import sys
import threading
from typing import TYPE_CHECKING

from hydra.core.utils import JobReturn, JobStatus
from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from cg.errors import USAGE_ERROR, one_line
from cg.tracking.liveness import PROCESS_TAG, STOPPED_TAG, on_this_host, process_tags

# Hydra builds this callback in every cg.run process before the job's config is checked, so MLflow is
# imported where a store is opened: a bad value is refused ~3 s sooner, without it
if TYPE_CHECKING:
    from mlflow.tracking import MlflowClient

FAILED_JOB_TAG = "cg.failed_job."  # + the job number: "<overrides>: <error>" on the parent run
JOB_TAG = "cg.job"  # a multirun job's number, on its run
PARENT_RUN_ENV = "CG_PARENT_RUN_ID"  # set by the multirun callback; a job's run nests under it
# set by the multirun callback too: the jobs of one multirun share its commit instead of asking git each
COMMIT_ENV = "CG_COMMIT"


def job_failed(hydra: DictConfig, tracking: DictConfig, error: BaseException) -> None:
    """Say in one line that a multirun's job failed, and record it on the parent (read when the multirun ends).

    ``hydra`` is the job's Hydra config (its number and overrides), ``tracking`` the job's ``tracking`` group."""
    from cg.tracking.store import open_store, shown  # noqa: PLC0415

    line = shown(f"job {hydra.job.num} ({' '.join(hydra.overrides.task)}): {one_line(error)}")
    print(f"error: {line}", file=sys.stderr)
    parent = os.environ.get(PARENT_RUN_ENV)
    if parent:
        client, _ = open_store(tracking.uri, tracking.experiment)
        client.set_tag(parent, f"{FAILED_JOB_TAG}{hydra.job.num}", line[:5000])


def jobs_table(client, experiment_id: str, parent: str) -> str:
    """The multirun's jobs, one line each: name, status, test mAP, run id; then the parent's id."""
    jobs = client.search_runs([experiment_id], f"tags.`mlflow.parentRunId` = '{parent}'", max_results=50000,
                              order_by=["attributes.start_time ASC"])
    width = max([len(run.info.run_name or "") for run in jobs] + [4])
    lines = [f"{'job':<{width}}  {'status':<8}  test mAP  run id"]
    for run in jobs:
        value = run.data.metrics.get("test_mAP")
        shown = f"{value:.4f}" if value is not None else "-"
        lines.append(f"{run.info.run_name or '':<{width}}  {run.info.status:<8}  {shown:>8}  {run.info.run_id}")
    return "\n".join([*lines, f"{len(jobs)} jobs under the parent run {parent}"])


def failed_jobs(client: MlflowClient, parent: str) -> dict[int, str]:
    """``job number -> line`` of the failed jobs recorded on the multirun's ``parent`` run so far."""
    tags = client.get_run(parent).data.tags
    return {int(k.removeprefix(FAILED_JOB_TAG)): v for k, v in tags.items() if k.startswith(FAILED_JOB_TAG)}


class ParentRunCallback(Callback):
    """Opens a parent run when every job of a multirun has passed its config check (the project's sweeper,
    ``hydra/sweeper=grid``, calls ``on_jobs_checked`` before launching the first: a bad value refuses the
    command before any run exists) and ends it when the multirun ends: FINISHED, or FAILED (with a tag per
    failed job) when a job failed; FAILED too when the multirun itself stops early; KILLED when Ctrl-C stopped
    it, with the jobs it stopped (all tagged ``cg.stopped=interrupted``).

    Jobs find the parent, and the commit it records, through environment variables, which also reach
    the worker processes of a parallel launcher (they are started after this hook runs): two git
    subprocesses per job (~10 ms) were a visible share of a short grid job.
    """

    def __init__(self) -> None:
        self.run_id: str | None = None
        self.experiment_id: str | None = None
        self.interrupted, self._sigint = False, None

    def _on_interrupt(self, signum: int, frame) -> None:
        self.interrupted = True  # then as Python's own handler: KeyboardInterrupt, reported in one line
        signal.default_int_handler(signum, frame)

    def on_jobs_checked(self, config: DictConfig) -> None:
        """Open the parent run (with the provenance tags of a job's run) and tell the jobs where it is."""
        from cg.tracking.mlflow_run import git_commit, run_tags  # noqa: PLC0415
        from cg.tracking.store import open_store, shown  # noqa: PLC0415

        client, self.experiment_id = open_store(config.tracking.uri, config.tracking.experiment)
        arguments = " ".join(sys.argv[1:])
        tags = {**run_tags("parent", f"python -m cg.run {arguments}", git_commit()), **process_tags()}
        name = shown(f"multirun {arguments}")
        self.run_id = client.create_run(self.experiment_id, tags=tags, run_name=name).info.run_id
        os.environ[PARENT_RUN_ENV], os.environ[COMMIT_ENV] = self.run_id, tags["cg.commit"]
        # a job's exception stops the sweep before on_multirun_end; the parent must not stay RUNNING
        atexit.register(self._end, config, early=True)
        # Python's own Ctrl-C handler only (not one that ignores it, as a shell does for a background job),
        # and only in the main thread, where Python takes signals
        if threading.current_thread() is threading.main_thread() and \
                signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            self._sigint = signal.signal(signal.SIGINT, self._on_interrupt)

    def on_job_end(self, config: DictConfig, job_return: JobReturn, **kwargs) -> None:
        if job_return.status == JobStatus.FAILED and os.environ.get(PARENT_RUN_ENV):  # a multirun's job hit
            # an unexpected error: Hydra shows its traceback when the multirun ends
            job_failed(config.hydra, config.tracking, job_return._return_value)  # the exception itself (the property re-raises it)

    def on_multirun_end(self, config: DictConfig, **kwargs) -> None:
        atexit.unregister(self._end)
        if self._end(config):  # jobs that failed on bad input said why; the command exits as a single run would
            raise SystemExit(USAGE_ERROR)

    def _end(self, config: DictConfig, early: bool = False) -> bool:
        """End the parent; returns whether any job failed."""
        if self.run_id is None:
            return False
        from cg.tracking.store import client_for, open_store  # noqa: PLC0415

        if self.interrupted:  # before open_store reaps them: the jobs Ctrl-C stopped did not die of a fault
            self._stop_running_jobs(client_for(config.tracking.uri))
        client, experiment_id = open_store(config.tracking.uri, config.tracking.experiment)  # reaps dead jobs' runs
        failed = sorted({*failed_jobs(client, self.run_id), *self._failed_runs(client, experiment_id)})
        if failed:
            client.set_tag(self.run_id, "cg.failed_jobs", ",".join(map(str, failed)))
        if self.interrupted:
            client.set_tag(self.run_id, STOPPED_TAG, "interrupted")
        status = "KILLED" if self.interrupted else "FAILED" if failed or early else "FINISHED"
        client.set_terminated(self.run_id, status)
        if not early:
            print(jobs_table(client, experiment_id, self.run_id))
        os.environ.pop(PARENT_RUN_ENV, None)
        os.environ.pop(COMMIT_ENV, None)
        if self._sigint is not None:
            signal.signal(signal.SIGINT, self._sigint)
        self.run_id, self._sigint = None, None
        return bool(failed)

    def _stop_running_jobs(self, client: MlflowClient) -> None:
        """End KILLED (tagged interrupted) the parent's jobs still RUNNING on this machine: Ctrl-C reached
        their processes too, and a worker killed by its pool before it could end its own run says nothing."""
        query = f"tags.`mlflow.parentRunId` = '{self.run_id}' and attributes.status = 'RUNNING'"
        for run in client.search_runs([self.experiment_id], query, max_results=5000):
            if on_this_host(run.data.tags.get(PROCESS_TAG, "")):
                client.set_tag(run.info.run_id, STOPPED_TAG, "interrupted")
                client.set_terminated(run.info.run_id, "KILLED")

    def _failed_runs(self, client: MlflowClient, experiment_id: str) -> set[int]:
        """The jobs whose run ended FAILED: one that raised, or whose process died (a killed worker or
        submitit job reports nothing itself; the store's reaping ends its run FAILED)."""
        query = f"tags.`mlflow.parentRunId` = '{self.run_id}' and attributes.status = 'FAILED'"
        runs = client.search_runs([experiment_id], query, max_results=5000)
        return {int(run.data.tags[JOB_TAG]) for run in runs if JOB_TAG in run.data.tags}
