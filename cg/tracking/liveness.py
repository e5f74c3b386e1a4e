"""Runs whose process died: a SIGKILL, an OOM kill or a lost node leave a run RUNNING for good.

Every run records which process writes it (``cg.process``: host, boot, pid and the pid's start time, so a
reused pid or a reboot is not mistaken for the writer). Whenever a ``cg`` command opens a store, the
RUNNING runs written on this host whose process is gone are ended FAILED with a ``cg.failure`` tag.
Runs of other hosts are left alone: their processes cannot be seen from here.
"""
from __future__ import annotations

import os
import socket
import time
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the Hydra callback of every cg.run imports this module before the job's config is checked
    from mlflow.tracking import MlflowClient

PROCESS_TAG = "cg.process"
FAILURE_TAG = "cg.failure"  # why a run ended FAILED without raising (its process died)
STOPPED_TAG = "cg.stopped"  # "interrupted" on a run the user stopped, which a pruned trial's KILLED is not


def _boot_id() -> str:
    try:
        return Path("/proc/sys/kernel/random/boot_id").read_text().strip()
    except OSError:
        return "unknown"


def _start_time(pid: int) -> str | None:
    """The pid's start time in clock ticks since boot (Linux), "unknown" where /proc is absent, None if no
    such process."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return None if Path("/proc/self/stat").exists() else _exists_elsewhere(pid)
    except OSError:
        return "unknown"
    return stat.rsplit(")", 1)[1].split()[19]  # field 22; the command name before ")" may hold spaces


def _exists_elsewhere(pid: int) -> str | None:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return None
    except PermissionError:
        pass
    return "unknown"


def process_tags() -> dict[str, str]:
    """``{cg.process: "host boot pid start"}`` of this process."""
    pid = os.getpid()
    return {PROCESS_TAG: " ".join([socket.gethostname(), _boot_id(), str(pid), _start_time(pid) or "unknown"])}


def on_this_host(process: str) -> bool:
    """Whether the process a ``cg.process`` tag names ran on this machine (where its liveness can be seen)."""
    return process.split(" ")[0] == socket.gethostname()


def died(process: str) -> bool:
    """Whether the process a ``cg.process`` tag names is certainly gone (False when it cannot be told)."""
    try:
        _, boot, pid, start = process.split(" ")
    except ValueError:
        return False
    if not on_this_host(process):
        return False
    if boot != _boot_id() and "unknown" not in (boot, _boot_id()):
        return True  # the machine rebooted since
    now = _start_time(int(pid))
    return now is None or "unknown" not in (now, start) and now != start


def reap(client: MlflowClient, experiment_id: str, by: str) -> int:
    """End FAILED every RUNNING run of ``experiment_id`` whose process died; returns how many."""
    running = client.search_runs([experiment_id], "attributes.status = 'RUNNING'", max_results=5000)
    dead = [run for run in running if died(run.data.tags.get(PROCESS_TAG, ""))]
    for run in dead:
        when = time.strftime("%Y-%m-%d %H:%M:%S")
        client.set_tag(run.info.run_id, FAILURE_TAG,
                       f"process {run.data.tags[PROCESS_TAG].split(' ')[2]} died; found at {when} by {by}")
        client.set_terminated(run.info.run_id, "FAILED")
    return len(dead)
