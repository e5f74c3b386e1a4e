"""Choosing a method's settings without the test objects: the ``selection=`` axis.

A selection turns the split into rounds of (objects fitted, objects scored) and the objects the chosen
setting is finally fitted on. ``val``: one round, fit on the split's train objects and score its val
objects; the final fit is that same fit (today's early stopping is this with epochs as the setting).
``cv``: k seeded folds over the train and val objects together, then a refit on all of them;
``cv_category``: the same with whole categories held out per fold. A selection is called with the split,
each node's object index and the objects' names. Test objects are never in a round: ``Split`` keeps them
apart and no selection is given them.
"""
from __future__ import annotations

import itertools
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from cg import data
from cg.errors import ConfigError
from cg.train.protocol import Split


@dataclass(frozen=True)
class Rounds:
    """Object indices (into ``NodeFeatures.objects``): ``rounds`` of ``(fitted (a,), scored (b,))``, disjoint
    within a round; ``final (c,)`` the objects of the final fit. ``cv`` says whether the rounds are folds."""

    rounds: list[tuple[Tensor, Tensor]]
    final: Tensor
    cv: bool

    @property
    def known(self) -> Tensor:
        """Every object a selection may read a label of, sorted: the fitted and scored objects of all rounds."""
        parts = [self.final, *(t for pair in self.rounds for t in pair)]
        return torch.unique(torch.cat(parts))


def split_objects(split: Split, node_object: Tensor) -> dict[str, Tensor]:
    """``{"train"|"val"|"test": sorted object indices}`` of the split's nodes."""
    return {name: torch.unique(node_object[getattr(split, name)]) for name in ("train", "val", "test")}


@dataclass
class ValSelection:
    """Fit on the train objects, score the val objects; the final fit is on the train objects."""

    def __call__(self, split: Split, node_object: Tensor, objects: list[str] | None = None) -> Rounds:
        parts = split_objects(split, node_object)
        return Rounds([(parts["train"], parts["val"])], parts["train"], cv=False)


def _known(split: Split, node_object: Tensor) -> Tensor:
    objects = split_objects(split, node_object)
    return torch.cat([objects["train"], objects["val"]]).sort().values


def _check_folds(folds: int, available: int, what: str) -> None:
    if not 2 <= folds <= available:
        raise ConfigError(f"selection.folds={folds}: expected 2 <= folds <= {available} ({what})")


def _rounds(known: Tensor, fold_of: Tensor, folds: int) -> Rounds:
    """Fold f scores the ``known`` objects with ``fold_of == f`` and fits the rest; the final fit is on all."""
    return Rounds([(known[fold_of != f], known[fold_of == f]) for f in range(folds)], known, cv=True)


@dataclass
class CrossValidation:
    """``folds`` seeded folds over the train and val objects together; the final fit is on all of them."""

    folds: int = 5
    seed: int = 0

    def __call__(self, split: Split, node_object: Tensor, objects: list[str] | None = None) -> Rounds:
        known = _known(split, node_object)
        _check_folds(self.folds, len(known), "the train and val objects")
        order = torch.randperm(len(known), generator=torch.Generator().manual_seed(self.seed))
        fold_of = torch.empty(len(known), dtype=torch.long)
        fold_of[order] = torch.arange(len(known)) % self.folds
        return _rounds(known, fold_of, self.folds)


@dataclass
class CategoryCrossValidation:
    """``cv`` whose folds hold out whole coarse categories (``cg.data.object_categories``), as Housekeep's split
    holds out its test categories: a fold's objects share no category with the objects fitted. The
    categories, in an order the seed shuffles, each go to the fold with the fewest objects so far; an object
    with no category is a category of its own. ``objects``: the names of the object indices."""

    folds: int = 5
    seed: int = 0

    def __call__(self, split: Split, node_object: Tensor, objects: list[str] | None = None) -> Rounds:
        if objects is None:
            raise ValueError("selection=cv_category needs the objects' names")
        known = _known(split, node_object)
        of = data.object_categories()
        group = [of.get(objects[i], objects[i]) for i in known.tolist()]
        names = sorted(set(group))
        _check_folds(self.folds, len(names), "the categories of the train and val objects")
        sizes, load, fold_of_group = Counter(group), [0] * self.folds, {}
        for i in torch.randperm(len(names), generator=torch.Generator().manual_seed(self.seed)).tolist():
            fold = int(np.argmin(load))
            fold_of_group[names[i]] = fold
            load[fold] += sizes[names[i]]
        return _rounds(known, torch.tensor([fold_of_group[g] for g in group]), self.folds)


def candidates(search: Mapping[str, object]) -> list[dict[str, float]]:
    """The grid of a plain ``method.search`` mapping: every combination of its values, in order (a scalar is one
    value). ``{"pull": [0.1, 1], "temperature": 0.02}`` -> ``[{pull: 0.1, temperature: 0.02}, {pull: 1, ...}]``."""
    keys = list(search)
    values = [list(v) if isinstance(v, (list, tuple)) else [v] for v in (search[k] for k in keys)]
    for key, options in zip(keys, values):
        if not options or not all(isinstance(o, (int, float)) and not isinstance(o, bool) for o in options):
            raise ConfigError(f"method.search.{key}={options}: expected a number or a non-empty list of numbers")
    return [dict(zip(keys, map(float, combo))) for combo in itertools.product(*values)]


def best(scores: np.ndarray) -> int:
    """Index of the candidate with the best mean over rounds of ``scores (rounds, candidates)``; ties go to
    the first (grids list their most zero-shot-like candidate first)."""
    return int(np.argmax(scores.mean(axis=0)))
