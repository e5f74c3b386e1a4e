"""Hydra's submitit launchers (``hydra/launcher=submitit_local``, ``submitit_slurm``) as a multirun needs them.

Each job is capped at its share of the cores, as the joblib launcher caps its workers: the local
executor starts every job of a batch at once, so each gets ``cores // jobs`` threads
(``hydra.launcher.cpus_per_task`` when set, which on SLURM is what the task was given; a SLURM job
without it takes ``SLURM_CPUS_PER_TASK``). The tag ``cg.threads`` of each run shows what it had.
A job's output goes to its own log files (``<sweep dir>/.submitit/<job id>/``), so the line saying why a
job failed is repeated on this process's stderr when the batch ends.

Hydra instantiates launchers only from the ``hydra_plugins`` package, so they live here (found through
the checkout on PYTHONPATH, as ``cg`` is), and take the plugin's own option names with all its options.
"""
# Hydra imports every plugin module at start-up, before it is registered in sys.modules (so no
# ``from __future__ import annotations`` with dataclasses here), and in every process: heavy modules
# (torch, mlflow through cg.tracking) are imported where they are used, as the submitit plugin does.
import os
import sys
from collections.abc import Sequence

from hydra.core.config_search_path import ConfigSearchPath
from hydra.core.config_store import ConfigStore
from hydra.core.utils import JobReturn
from hydra.plugins.search_path_plugin import SearchPathPlugin
from hydra_plugins.hydra_submitit_launcher.config import LocalQueueConf, SlurmQueueConf
from hydra_plugins.hydra_submitit_launcher.submitit_launcher import LocalLauncher, SlurmLauncher
from joblib import cpu_count

# what joblib's loky sets for its workers; read by the libraries a job's own subprocesses load
THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "BLIS_NUM_THREADS",
                    "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")


def cap_threads(threads: int) -> None:
    """Run this process's numerical work (torch, OpenMP, BLAS) on ``threads`` threads."""
    import torch

    for name in THREAD_VARIABLES:
        os.environ[name] = str(threads)
    torch.set_num_threads(threads)


def threads_per_job(jobs: int, cpus_per_task: int | None) -> int:
    """What each of ``jobs`` jobs running at once on this machine gets: its ``cpus_per_task`` if given,
    else an equal share of the cores (at least 1)."""
    return cpus_per_task or max(cpu_count() // max(jobs, 1), 1)


class _Capped:
    """The part both launchers add: ``launch`` decides the cap (``_threads``, per launcher) here, and it is
    pickled into every job with the launcher."""

    job_threads: int | None = None

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        self.job_threads = self._threads(len(job_overrides))
        try:
            return super().launch(job_overrides, initial_job_idx)
        finally:  # a job that died raises here: the others' reasons are still worth saying
            self._repeat_errors(range(initial_job_idx, initial_job_idx + len(job_overrides)))

    def _repeat_errors(self, numbers: range) -> None:
        """Say here why each job of this batch failed (its own stderr went to its log file)."""
        from cg.tracking.callbacks import PARENT_RUN_ENV, failed_jobs
        from cg.tracking.store import open_store

        parent = os.environ.get(PARENT_RUN_ENV)
        if parent:
            client, _ = open_store(self.config.tracking.uri, self.config.tracking.experiment)
            for number, line in sorted(failed_jobs(client, parent).items()):
                if number in numbers:
                    print(f"error: {line}", file=sys.stderr)

    def __call__(self, *args, **kwargs) -> JobReturn:  # runs in the job's process
        threads = self.job_threads or int(os.environ.get("SLURM_CPUS_PER_TASK", 0))
        if threads:
            cap_threads(threads)
        return super().__call__(*args, **kwargs)


class CappedLocalLauncher(_Capped, LocalLauncher):
    def _threads(self, jobs: int) -> int:
        return threads_per_job(jobs, self.params.get("cpus_per_task"))


class CappedSlurmLauncher(_Capped, SlurmLauncher):
    def _threads(self, jobs: int) -> int | None:
        return self.params.get("cpus_per_task")  # each task has its own cores; None: SLURM's count


class CappedLaunchers(SearchPathPlugin):
    """Adds no search path: Hydra calls this hook after it has imported every plugin module, which is late
    enough for these entries to replace the submitit plugin's own under the same option names."""

    def manipulate_search_path(self, search_path: ConfigSearchPath) -> None:
        store = ConfigStore.instance()
        for name, schema, launcher in (("submitit_local", LocalQueueConf, CappedLocalLauncher),
                                       ("submitit_slurm", SlurmQueueConf, CappedSlurmLauncher)):
            node = schema(_target_=f"{__name__}.{launcher.__name__}")
            store.store(group="hydra/launcher", name=name, node=node, provider="cg")
