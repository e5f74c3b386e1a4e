"""A study from a search-space file: open (or resume, or join) it, run trials up to a total count,
write the best trial's config."""
from __future__ import annotations

import fcntl
import re
import sys
import time
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import optuna
from hydra.core.override_parser.overrides_parser import OverridesParser
from optuna.exceptions import ExperimentalWarning
from optuna.storages import RDBStorage, RetryHeartbeatStaleTrialCallback
from optuna.study import Study
from optuna.trial import FrozenTrial, TrialState

from cg.config import CONF
from cg.outputs import output_root
from cg.sweep.best import write_best
from cg.sweep.compose import check_space
from cg.sweep.parent import Tracking
from cg.sweep.search import live_trials, make_pruner, make_sampler, make_storage
from cg.sweep.spec import SweepSpec, SweepSpecError
from cg.sweep.trial import COUNTED, Objective, Surplus, SweepError
from cg.tracking.store import shown

STUDY_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
MAX_FAILED_IN_A_ROW = 5  # trials that raise (e.g. a diverged loss) are resampled, but not forever


@dataclass(frozen=True)
class SweepOptions:
    """What the command line may change about a search-space file's study."""

    n_trials: int | None = None  # the total of finished + pruned trials; None: the file's n_trials
    storage: str | None = None  # an SQLAlchemy URL; None: sqlite in the study folder
    study_name: str | None = None
    overrides: tuple[str, ...] = ()  # Hydra overrides after the file's fixed ones
    directory: Path | None = None  # the study folder; None: outputs/sweeps/<study>
    export: bool = False  # also write the best config into conf/experiment/ (a tracked file)


@dataclass(frozen=True)
class SweepResult:
    study: Study
    best: FrozenTrial | None
    best_path: Path | None


def run_study(spec: SweepSpec, options: SweepOptions = SweepOptions(), out: Callable[[str], None] = print) -> SweepResult:
    """Run ``spec``'s study until it holds ``n_trials`` finished + pruned trials (those of earlier or
    concurrent processes included)."""
    name = options.study_name or spec.name
    if not STUDY_NAME.fullmatch(name):
        raise SweepSpecError(f"study name {name!r}: expected letters, digits, '_', '.' or '-' (it names a folder "
                             "and a config file), starting with a letter or digit")
    n_trials = spec.n_trials if options.n_trials is None else options.n_trials
    base = (*spec.overrides, *options.overrides)
    _check_command_line(spec, options.overrides)
    full = check_space(spec, list(base))
    directory = (options.directory or output_root() / "sweeps" / name).resolve()
    storage_url = options.storage or f"sqlite:///{directory / 'optuna.db'}"
    with study_lock(directory):
        tracking = Tracking.open(full.tracking.uri, full.tracking.experiment)
        study, storage = _open_study(spec, name, storage_url, tracking)
        command = shown(" ".join(["python -m cg.sweep", *sys.argv[1:]]))  # a --storage password stays out of MLflow
        parent = tracking.parent_run(study, storage, spec, command, base)
    out(f"study {name} in {shown(storage_url)}: {_counted(study)}/{n_trials} trials done; MLflow parent run {parent}")
    objective = Objective(spec, base, tracking, parent, directory, n_trials)
    try:
        _optimize(study, objective, n_trials, _Progress(spec, n_trials, out), spec.heartbeat["interval"], out)
    except BaseException as error:  # Ctrl-C or a fault: the parent must not say RUNNING for good
        tracking.stop_parent(parent, study, interrupted=isinstance(error, KeyboardInterrupt))
        raise
    best = _best(study)
    if best is None:
        return SweepResult(study, None, None)
    tracking.close_parent(parent, study, best, spec.objective)
    path = write_best(directory / "experiment", name, spec, base, best, search_path=directory)
    if options.export:
        path = write_best(CONF / "experiment", name, spec, base, best)
    return SweepResult(study, best, path)


@contextmanager
def study_lock(directory: Path) -> Iterator[None]:
    """Serialise opening a study among the workers on this machine: creating sqlite tables, the study
    and its parent run all race otherwise (the lock goes with the file's close)."""
    directory.mkdir(parents=True, exist_ok=True)
    with open(directory / ".lock", "w") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        yield


def _check_command_line(spec: SweepSpec, overrides: tuple[str, ...]) -> None:
    searched = {p.key for p in spec.params}
    for item in OverridesParser.create().parse_overrides(list(overrides)):
        if item.key_or_group in searched:
            raise SweepSpecError(f"command line: {item.input_line!r} sets a parameter that {spec.path} searches")


def _open_study(spec: SweepSpec, name: str, url: str, tracking: Tracking) -> tuple[Study, RDBStorage]:
    def on_stale(study: Study, trial: FrozenTrial) -> None:
        # the process running this trial died: its MLflow run says RUNNING forever unless told
        tracking.fail_trial_runs(name, trial.number)
        retry(study, trial)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExperimentalWarning)  # heartbeats are "experimental" since Optuna 2.9
        retry = RetryHeartbeatStaleTrialCallback(max_retry=1)
        storage = make_storage(url, spec, on_stale)
    study = optuna.create_study(storage=storage, study_name=name, direction=spec.direction, load_if_exists=True,
                                sampler=make_sampler(spec), pruner=make_pruner(spec))
    return study, storage


def _optimize(study: Study, objective: Objective, n_trials: int, progress: _Progress, poll: int,
              out: Callable[[str], None]) -> None:
    """One trial at a time until the study holds ``n_trials`` counted ones; while other workers run the
    rest, wait: one of theirs may yet fail (or its process die) and need redoing."""
    failed, waiting = 0, False
    while True:
        running = live_trials(study)  # first: a dead worker's trial is failed, and handed back for retrying
        done = _counted(study)
        if done >= n_trials:
            return
        if done + running >= n_trials:
            if not waiting:
                out(f"waiting for {running} trial(s) running elsewhere")
            waiting = True
            time.sleep(poll)
            continue
        waiting = False
        try:
            study.optimize(objective, n_trials=1, catch=(FloatingPointError, Surplus), callbacks=[progress])
        except ValueError as error:  # Optuna's words when a worker failed this live trial as stale (a late
            if "Cannot tell a FAIL trial" not in str(error):  # heartbeat on a loaded machine): it is retried
                raise
            out("a trial of this worker was failed as stale by another (its heartbeat came late); going on")
            continue
        last = progress.last
        failed = failed + 1 if last.state == TrialState.FAIL and not last.user_attrs.get("sweep.surplus") else 0
        if failed >= MAX_FAILED_IN_A_ROW:
            raise SweepError(f"{failed} trials in a row failed; see the errors above")


def _counted(study: Study) -> int:
    return len(study.get_trials(deepcopy=False, states=COUNTED))


def _best(study: Study) -> FrozenTrial | None:
    return study.best_trial if study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)) else None


class _Progress:
    """Prints one line per trial: how far, what it tried, what it got, the best so far."""

    def __init__(self, spec: SweepSpec, n_trials: int, out: Callable[[str], None]):
        self.spec, self.n_trials, self.out = spec, n_trials, out
        self.started, self.last = time.monotonic(), None

    def __call__(self, study: Study, trial: FrozenTrial) -> None:
        self.last = trial
        seconds = time.monotonic() - self.started
        self.started = time.monotonic()
        tried = " ".join(f"{k}={_short(v)}" for k, v in trial.params.items())
        best = _best(study)
        summary = f"best {best.value:.4f} (trial {best.number})" if best else "no best yet"
        self.out(f"[{_counted(study)}/{self.n_trials}] trial {trial.number} {self._outcome(trial)} | {tried} | "
                 f"{summary} | {seconds:.1f} s")

    def _outcome(self, trial: FrozenTrial) -> str:
        if trial.state == TrialState.COMPLETE:
            return f"{self.spec.objective} {trial.value:.4f}"
        if trial.state == TrialState.PRUNED and trial.intermediate_values:
            step = max(trial.intermediate_values)
            return f"pruned at epoch {step} (val_mAP {trial.intermediate_values[step]:.4f})"
        return trial.state.name.lower()


def _short(value: object) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)
