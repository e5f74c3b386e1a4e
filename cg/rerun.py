"""``python -m cg.rerun``: rerun finished runs of a store, each with its own command, seed and thread count, into
a scratch store, and say which numbers came out the same.

    python -m cg.rerun --page unseen.md            # the runs a report page is built from
    python -m cg.rerun --run RUN_ID [--run ...]    # given runs
    python -m cg.rerun --all --sample 10           # 10 of the store's job runs, drawn with --seed
    python -m cg.rerun --page unseen.md --threads 2 train.precision=bf16   # how far numbers move when...

A run is rebuilt from its ``cg.command`` (the overrides it ran with) on this checkout's ``conf/``; a config
naming a ``_target_`` that no option of ``conf/`` names is refused, and so is one whose params differ from
those the run logged (a recipe edited since: check out the run's commit to rerun it). ``--threads N`` and
extra overrides change every rerun the same way, to measure how far numbers move. Prints one line per run
(exact, or the largest |difference| and its metric), both machines and commits, and exits 1 when any number
differs. Of ``--all`` or ``--page``, a run whose record no longer composes (or is refused) gets a ``refused``
line and the others go on; runs named by ``--run`` are all checked before the first reruns.
"""
from __future__ import annotations

import argparse
import os
import random
import shlex
import sys
from dataclasses import dataclass
from typing import TYPE_CHECKING

from cg.config import check_targets, compose, project_targets
from cg.errors import CommandLine, ConfigError, UserError, is_user_error, one_line, reported
from cg.outputs import output_root

# torch, MLflow and the job machinery (~4 s) are imported where a run is read or rerun, so that --help and a
# bad argument answer at once
if TYPE_CHECKING:
    from mlflow.entities import Run
    from mlflow.tracking import MlflowClient
    from omegaconf import DictConfig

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
    from cg.report.recipes import recipe  # noqa: PLC0415 - pandas, only when something reruns

    now = recipe(tuple(overrides_of(run))).params
    return {key: (value, now[key]) for key, value in run.data.params.items() if key in now and value != now[key]}


def prepared(run: Run, full: DictConfig) -> DictConfig:
    """The task config of ``full`` (``run``'s ``recomposed`` config) in its own output folder, with Hydra's
    state set as the job sees it; ``ConfigError`` when a value is out of today's range."""
    from cg.config.validation import validate  # noqa: PLC0415 - the job machinery, only when something reruns
    from cg.sweep.compose import prepare_job  # noqa: PLC0415

    task = prepare_job(full, output_root() / "rerun" / run.info.run_id, 0)
    validate(task)
    return task


def rerun(run: Run, task: DictConfig, threads: int | None = None) -> Run:
    """Run ``run`` again as ``task`` (``prepared``) with its thread count (or ``threads``); returns the new run."""
    import torch  # noqa: PLC0415
    from mlflow.tracking import MlflowClient  # noqa: PLC0415

    from cg.run import run as run_job  # noqa: PLC0415
    from cg.tracking.mlflow_run import RunContext  # noqa: PLC0415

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
    from cg.tracking.store import find_run  # noqa: PLC0415

    if args.run:
        return [find_run(client, run_id, args.tracking_uri) for run_id in args.run]
    if args.page:
        return [client.get_run(run_id) for run_id in page_runs(args.tracking_uri, args.experiment, args.page)]
    found = client.search_runs([experiment_id], "attributes.status = 'FINISHED' and tags.`cg.role` = 'job'",
                               max_results=50000, order_by=["attributes.start_time ASC"])
    return found


def page_runs(uri: str, experiment: str, page: str) -> list[str]:
    """The run ids a report page is built from."""
    from cg.report.__main__ import BUILDERS, inputs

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


def main(argv: list[str] | None = None) -> int:
    parser = CommandLine(prog="python -m cg.rerun", description=__doc__.splitlines()[0])
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument("--run", action="append", help="a run id (repeat for more)")
    which.add_argument("--page", help="the runs a report page is built from, e.g. unseen.md")
    which.add_argument("--all", action="store_true", help="every finished job run of the store")
    parser.add_argument("--sample", type=int, help="rerun this many of them, drawn at random with --seed")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tracking-uri", default=os.environ.get("MLFLOW_TRACKING_URI", "sqlite:///mlflow.db"))
    parser.add_argument("--experiment", default="clipgraphs")
    parser.add_argument("--into", help="the scratch store (default: sqlite under outputs/rerun)")
    parser.add_argument("--threads", type=int, help="torch threads of every rerun (default: each run's own)")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides applied to every rerun")
    args = parser.parse_intermixed_args(argv)
    from cg.tracking.store import open_store  # noqa: PLC0415 - MLflow, once the arguments are read

    with reported():
        for option, value in (("--sample", args.sample), ("--threads", args.threads)):
            if value is not None and value < 1:
                raise UserError(f"{option} {value}: expected >= 1")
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


if __name__ == "__main__":
    sys.exit(main())
