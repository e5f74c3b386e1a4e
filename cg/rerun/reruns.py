"""What ``python -m cg.rerun`` does: rebuild finished runs from their records, rerun them into a scratch store and
compare their numbers (the command line and its options are in :mod:`cg.rerun.__main__`)."""
from __future__ import annotations

import argparse
import random
import shlex
from dataclasses import dataclass

import torch
from mlflow.entities import Run
from mlflow.tracking import MlflowClient
from omegaconf import DictConfig

from cg.config import check_targets, compose, project_targets
from cg.config.validation import validate
from cg.errors import ConfigError, UserError, is_user_error, one_line, reported
from cg.outputs import output_root
from cg.report.reports import BUILDERS, inputs
from cg.report.recipes import recipe
from cg.run import run as run_job
from cg.sweep.compose import prepare_job
from cg.tracking.mlflow_run import RunContext
from cg.tracking.store import find_run, open_store

PREFIX = ["python", "-m", "cg.run"]
RERUN_TAG = "cg.rerun_of"  # on a rerun: the id of the run it repeats


@dataclass(frozen=True)
class Comparison:
    name: str
    run_id: str
    diffs: dict[str, float]  # metric -> |original - rerun|, over the metrics both logged
    machines: tuple[str, str]
    commits: tuple[str, str]

    @property
    def exact(self) -> bool:
        return all(d == 0 for d in self.diffs.values())


def overrides_of(run: Run) -> list[str]:
    command = shlex.split(run.data.tags.get("cg.command", ""))
    if command[:3] != PREFIX:
        raise ConfigError(f"run {run.info.run_id}: its cg.command {' '.join(command)!r} is not a python -m cg.run job")
    return command[3:]


def recomposed(run: Run, into: str, allowed: frozenset[str], changes: tuple[str, ...] = ()) -> DictConfig:
    """``run``'s config (``hydra`` node included) composed again from its command on this checkout's ``conf/``,
    then ``changes``, into the store ``into``; ``ConfigError`` naming the run when its command is not a job's,
    no longer composes, names a foreign ``_target_``, or composes params other than the run logged."""
    overrides = [*overrides_of(run), *changes, f"tracking.uri={into}", "train.progress=false"]
    try:
        full = compose(overrides, with_hydra=True)
    except Exception as error:
        if not is_user_error(error):
            raise
        raise ConfigError(f"run {run.info.run_id}: {one_line(error)}") from None
    check_targets(full, f"run {run.info.run_id}", allowed)
    drifted = drift(run)
    if drifted:
        shown = "; ".join(f"{key}: {then!r} then, {now!r} now" for key, (then, now) in sorted(drifted.items())[:3])
        more = f" and {len(drifted) - 3} more" if len(drifted) > 3 else ""
        raise ConfigError(f"run {run.info.run_id}: its command composes another config on this checkout than it ran "
                          f"({shown}{more}); expected the conf/ of its commit, "
                          f"{run.data.tags.get('cg.commit', 'unknown')[:12]}")
    return full


def drift(run: Run) -> dict[str, tuple[str, str]]:
    """``{key: (logged, composed now)}`` of the params ``run`` logged that its command composes to another value
    on this checkout's ``conf/`` (a recipe edited since): keys that cannot change a result aside (the report's
    :class:`~cg.report.recipes.Recipe`), and keys it did not log (older runs log fewer)."""
    now = recipe(tuple(overrides_of(run))).params
    return {key: (value, now[key]) for key, value in run.data.params.items() if key in now and value != now[key]}


def prepared(run: Run, full: DictConfig) -> DictConfig:
    """The task config of ``full`` (``run``'s ``recomposed`` config) in its own output folder, with Hydra's
    state set as the job sees it; ``ConfigError`` when a value is out of today's range."""
    task = prepare_job(full, output_root() / "rerun" / run.info.run_id, 0)
    validate(task)
    return task


def rerun(run: Run, task: DictConfig, threads: int | None = None) -> Run:
    """Run ``run`` again as ``task`` (``prepared``) with its thread count (or ``threads``); returns the new run."""
    before = torch.get_num_threads()
    torch.set_num_threads(threads or int(run.data.tags.get("cg.threads", before)))
    try:
        run_job(task, RunContext(tags={RERUN_TAG: run.info.run_id}))
    finally:
        torch.set_num_threads(before)
    client = MlflowClient(task.tracking.uri)
    experiment = client.get_experiment_by_name(task.tracking.experiment).experiment_id
    return client.search_runs([experiment], f"tags.`{RERUN_TAG}` = '{run.info.run_id}'",
                              order_by=["attributes.start_time DESC"], max_results=1)[0]


def compare(original: Run, again: Run) -> Comparison:
    shared = sorted(set(original.data.metrics) & set(again.data.metrics))
    diffs = {key: abs(original.data.metrics[key] - again.data.metrics[key]) for key in shared}
    tags = lambda key: (original.data.tags.get(key, "?"), again.data.tags.get(key, "?"))  # noqa: E731
    return Comparison(original.info.run_name, original.info.run_id, diffs, tags("cg.machine"), tags("cg.commit"))


def chosen_runs(client: MlflowClient, experiment_id: str, args: argparse.Namespace) -> list[Run]:
    if args.run:
        return [find_run(client, run_id, args.tracking_uri) for run_id in args.run]
    if args.page:
        return [client.get_run(run_id) for run_id in page_runs(args.tracking_uri, args.experiment, args.page)]
    found = client.search_runs([experiment_id], "attributes.status = 'FINISHED' and tags.`cg.role` = 'job'",
                               max_results=50000, order_by=["attributes.start_time ASC"])
    return found


def page_runs(uri: str, experiment: str, page: str) -> list[str]:
    """The run ids a report page is built from."""
    given = inputs(uri, experiment)
    for build in BUILDERS:
        built = build(given)
        if built.name == page:
            return [] if built.used.empty else list(built.used["run_id"])
    raise UserError(f"--page {page}: expected one of {', '.join(b(given).name for b in BUILDERS)}")


def line(c: Comparison) -> str:
    if c.exact:
        verdict = f"exact ({len(c.diffs)} metrics)"
    else:
        metric = max(c.diffs, key=c.diffs.get)
        verdict = f"DIFFERS: max |diff| {c.diffs[metric]:.3g} ({metric}; {sum(d > 0 for d in c.diffs.values())} metrics)"
    machines = c.machines[0] if c.machines[0] == c.machines[1] else f"{c.machines[0]} -> {c.machines[1]}"
    commits = c.commits[0][:12] if c.commits[0] == c.commits[1] else f"{c.commits[0][:12]} -> {c.commits[1][:12]}"
    return f"{c.name} {c.run_id}: {verdict} | machine {machines} | commit {commits}"


def rerun_all(args: argparse.Namespace) -> int:
    """What ``python -m cg.rerun`` does once its arguments are read (see :mod:`cg.rerun.__main__`); its exit code."""
    with reported():
        client, experiment_id = open_store(args.tracking_uri, args.experiment, create=False)
        runs = chosen_runs(client, experiment_id, args)
        if args.sample is not None:
            runs = random.Random(args.seed).sample(runs, min(args.sample, len(runs)))
        into = args.into or f"sqlite:///{(output_root() / 'rerun' / 'mlflow.db').resolve()}"
        allowed, changes = project_targets(), tuple(args.overrides)
        check_targets(compose(list(changes)), "the command line", allowed)  # bad overrides: before any rerun
        named = {run.info.run_id: recomposed(run, into, allowed, changes) for run in runs} if args.run else {}
        results, refused = [], 0
        for number, run in enumerate(runs, 1):
            try:
                task = prepared(run, named.get(run.info.run_id) or recomposed(run, into, allowed, changes))
            except ConfigError as error:
                refused += 1
                print(f"[{number}/{len(runs)}] {run.info.run_name} {run.info.run_id}: refused: {error}", flush=True)
                continue
            results.append(compare(run, rerun(run, task, args.threads)))
            print(f"[{number}/{len(runs)}] {line(results[-1])}", flush=True)
    return summary(results, refused, into)


def summary(results: list[Comparison], refused: int, into: str) -> int:
    """Print the largest difference per metric and the count of exact reruns; the exit code (1: any differs)."""
    exact = sum(r.exact for r in results)
    worst = {}
    for result in results:
        for metric, diff in result.diffs.items():
            worst[metric] = max(worst.get(metric, 0.0), diff)
    moved = sorted((m for m in worst if worst[m] > 0), key=lambda m: -worst[m])
    if moved:
        print("max |diff| per metric: " + ", ".join(f"{m} {worst[m]:.3g}" for m in moved))
    also = f"; {refused} refused" if refused else ""
    print(f"{exact} of {len(results)} runs reproduced exactly{also} (reruns in {into})")
    return 0 if exact == len(results) and not refused else 1

