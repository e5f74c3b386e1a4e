"""Which runs fill a report cell: those whose logged params equal the params of the cell's recipe.

A recipe is a ``python -m cg.run`` command line (its overrides); its params are what such a run logs
(``cg.tracking.params.run_params`` of the composed config). A run belongs to the cell when every param
matches, except those that cannot change a result: the labels and seeds that name it, where files live,
and how progress is shown. A run that has the cell's group choices but differs anywhere else (a debugging
run with ``train.epochs=20``, a learning rate tried once) is another configuration, never merged into it.
"""
from __future__ import annotations

import functools
import re
from dataclasses import dataclass
from typing import NamedTuple

import pandas as pd
from omegaconf import OmegaConf

from cg.config import compose
from cg.tracking.params import LABELS, run_params

INTERPOLATION = re.compile(r"\$\{(\.*)([A-Za-z_][\w.]*)\}")  # ${seed}, ${..temperature}; not resolvers
IGNORED = frozenset({*LABELS, "seed", "sweep.study", "sweep.trial", "train.progress", "train.tsne", "images",
                     "extract.store", "features.source.store", "extract.mapping", "arch.weights"})


class _Composed(NamedTuple):
    params: dict[str, str]  # what a run of the recipe logs, ignored keys removed
    ignored: frozenset[str]
    links: dict[str, str]  # key -> the key whose value it interpolates


@dataclass(frozen=True)
class Recipe:
    """A cell's command line and the params its runs log (ignored keys removed, values as MLflow stores them).

    The command's config is composed when a param is first read (~0.1-0.5 s each): a cell no run reaches
    needs only its command, and a store of a few runs leaves most of a report's cells so."""

    overrides: tuple[str, ...]

    @property
    def command(self) -> str:
        return " ".join(["python -m cg.run", *self.overrides])

    @functools.cached_property
    def _composed(self) -> _Composed:
        full = compose(list(self.overrides), with_hydra=True)
        task = OmegaConf.masked_copy(full, [k for k in full if k != "hydra"])
        choices = {k: v for k, v in full.hydra.runtime.choices.items() if not k.startswith("hydra") and v is not None}
        links = interpolated(task)
        ignored = IGNORED | {key for key, source in links.items() if source == "seed"}
        params = {key: str(value)[:6000] for key, value in run_params(task, choices).items() if key not in ignored}
        return _Composed(params, ignored, links)

    @property
    def params(self) -> dict[str, str]:
        return self._composed.params

    @property
    def ignored(self) -> frozenset[str]:
        """Keys that cannot change a result: IGNORED and what follows the seed."""
        return self._composed.ignored

    def source(self, key: str) -> str:
        """The key whose value ``key`` copies (``loss.fn.temperature: ${..temperature}``), else ``key``."""
        links = self._composed.links
        while key in links:
            key = links[key]
        return key


@functools.cache
def recipe(overrides: tuple[str, ...]) -> Recipe:
    """The recipe of ``python -m cg.run OVERRIDES``, one per report (composed once, when first compared)."""
    return Recipe(tuple(overrides))


def interpolated(task) -> dict[str, str]:
    """``{key: source}`` for each value that is exactly one interpolation of another key (``protocol.split.seed:
    ${seed}``, ``loss.fn.temperature: ${..temperature}``), relative ones made absolute."""
    plain = OmegaConf.to_container(task, resolve=False)
    found: dict[str, str] = {}

    def walk(node: object, path: list[str]) -> None:
        if isinstance(node, dict):
            for key, value in node.items():
                walk(value, [*path, str(key)])
        elif isinstance(node, str) and (match := INTERPOLATION.fullmatch(node)):
            dots, target = match.groups()
            base = path[:-1][:len(path) - len(dots)] if dots else []
            found[".".join(path)] = ".".join([*base, target])

    walk(plain, [])
    return found


def compared(runs: pd.DataFrame, cell: Recipe) -> list[str]:
    """The param columns ``cell`` is compared on (those it does not ignore)."""
    return [c for c in runs.columns if c.startswith("params.") and c[7:] not in cell.ignored]


def matching(runs: pd.DataFrame, cell: Recipe, free: tuple[str, ...] = ()) -> pd.DataFrame:
    """The runs whose params equal ``cell``'s, keys under a ``free`` group (``"loss"`` frees ``loss`` and
    ``loss.*``) aside; a param the recipe has and a run lacks, or the other way round, is a difference:
    :func:`consistent` with every param present."""
    found = consistent(runs, cell, free)
    for column in [f"params.{key}" for key in cell.params if not _free(key, free, cell)]:
        found = found[found[column].notna()] if column in found else found.iloc[0:0]
    for column in compared(found, cell):
        if column[7:] not in cell.params and not _free(column[7:], free, cell):
            found = found[found[column].isna()]
    return found


def consistent(runs: pd.DataFrame, cell: Recipe, free: tuple[str, ...] = ()) -> pd.DataFrame:
    """The runs that log no value other than ``cell``'s for any of its params (``free`` groups aside, as in
    :func:`matching`): a param a run did not log is not held against it (synthetic or older runs log
    fewer), but a debugging run's ``train.epochs=20`` is."""
    if runs.empty:
        return runs
    keys = [key for key in cell.params if f"params.{key}" in runs and not _free(key, free, cell)]
    logged = runs[[f"params.{key}" for key in keys]]
    wanted = pd.Series([cell.params[key] for key in keys], index=logged.columns, dtype=object)
    return runs[(logged.isna() | logged.astype(str).eq(wanted)).all(axis=1)]


def split(runs: pd.DataFrame, cell: Recipe, free: tuple[str, ...] = ()) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(the runs :func:`consistent` with ``cell``, the others: another configuration with the same choices)."""
    kept = consistent(runs, cell, free)
    return kept, runs.drop(kept.index)


def departures(run: pd.Series, cell: Recipe, free: tuple[str, ...] = ()) -> list[str]:
    """``key=value (recipe: other)`` for the params ``run`` logged that :func:`consistent` holds against it."""
    found = []
    for key, value in sorted(cell.params.items()):
        theirs = run.get(f"params.{key}")
        if not _free(key, free, cell) and theirs is not None and not pd.isna(theirs) and str(theirs) != value:
            found.append(f"`{key}={theirs}` (recipe: {value})")
    return found


def _free(key: str, free: tuple[str, ...], cell: Recipe) -> bool:
    """Whether ``key``, or the key it copies, is under one of the ``free`` groups (``"loss"`` frees ``loss`` and
    ``loss.*``; ``"loss.temperature"`` frees ``loss.fn.temperature: ${..temperature}`` too)."""
    return any(k == g or k.startswith(g + ".") for g in free for k in (key, cell.source(key)))


def differences(run: pd.Series, cell: Recipe) -> list[str]:
    """``key=value (recipe: other)`` for each compared param where ``run`` departs from ``cell``."""
    found = []
    keys = sorted(set(cell.params) | {c[7:] for c in compared(run.to_frame().T, cell)})
    for key in keys:
        ours, theirs = cell.params.get(key), run.get(f"params.{key}")
        theirs = None if theirs is None or pd.isna(theirs) else str(theirs)
        if ours != theirs:
            found.append(f"`{key}={theirs}` (recipe: {ours})")
    return found


def near_misses(runs: pd.DataFrame, cell: Recipe, keys: tuple[str, ...]) -> pd.DataFrame:
    """Runs with the cell's values of ``keys`` (its group choices) that do not match it: other configurations."""
    close = runs
    for key in keys:
        column = f"params.{key}"
        close = close[close[column].eq(cell.params.get(key))] if column in close else close.iloc[0:0]
    return close.drop(matching(close, cell).index)


def other_configurations(left: pd.DataFrame, cell: Recipe, free: tuple[str, ...] = (),
                         who: str = "the cell's choices") -> str:
    """One sentence on the runs ``left`` out of a cell for changing something else (``""`` when none): how
    many, and the newest one's first three :func:`departures` from ``cell``."""
    if left.empty:
        return ""
    example = departures(left.iloc[-1], cell, free)[:3]
    runs_of = f"1 run with {who} ran" if len(left) == 1 else f"{len(left)} runs with {who} ran"
    return (f"{runs_of} another configuration and {'is' if len(left) == 1 else 'are'} left out "
            f"(the newest: {', '.join(example)}).")
