"""Adapters of zero-shot CLIP for ``method=prototypes|wise|cache``: one call interface for selection.

An adapter is called with the training rows and, for F rounds (folds) at once, which rows each round
fits, and G candidate settings; it returns the scores of the queries under every (round, candidate):

    adapter(x (n, d), targets (n, R), rooms (R, d), weights (F, n), settings {name: (G,)}, queries (q, d))
        -> (F, G, q, R) logits

Every adapter is zero-shot CLIP at its most conservative setting (pull -> inf, alpha = 0).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import ClassVar

import torch
from torch import Tensor

from cg.errors import ConfigError
from cg.model.cache import cache_logits
from cg.model.prototypes import fit_table


def _problems(weights: Tensor, settings: dict[str, Tensor]) -> tuple[Tensor, dict[str, Tensor]]:
    """Every (round, candidate) pair as one problem, rounds outermost: weights ``(F*G, n)``, settings ``(F*G,)``."""
    rounds, grid = len(weights), len(next(iter(settings.values())))
    expanded = {k: v.float().repeat(rounds) for k, v in settings.items()}
    return weights.repeat_interleave(grid, dim=0), expanded


def check_settings(adapter, settings: dict[str, list[float]]) -> None:
    """``ConfigError`` unless ``settings`` name exactly the ``SETTINGS`` of ``adapter`` (a class or an instance)
    and every candidate value is at least its minimum (``None``: above 0), before anything is fitted with them.
    An adapter of a user's own that declares no ``SETTINGS`` checks its settings itself."""
    names, method = getattr(adapter, "SETTINGS", None), getattr(adapter, "METHOD", "?")
    if names is None:
        return
    missing, extra = [n for n in names if n not in settings], sorted(set(settings) - set(names))
    if missing or extra:
        raise ConfigError(f"method={method}: method.search must set exactly {list(names)} "
                          f"(missing {missing}, unknown {extra})")
    for name, minimum in names.items():
        bad = [v for v in settings[name] if (v <= 0 if minimum is None else v < minimum)]
        if bad:
            expected = "> 0" if minimum is None else f">= {minimum:g}"
            raise ConfigError(f"method.search.{name}={bad[0]:g}: expected values {expected} (method={method})")


def _check(adapter, settings: dict[str, Tensor]) -> None:
    check_settings(adapter, {name: value.tolist() for name, value in settings.items()})


@dataclass
class Prototypes:
    """Anchored room prototypes: settings ``pull`` and ``temperature`` (see :mod:`cg.model.prototypes`)."""

    METHOD: ClassVar[str] = "prototypes"
    SETTINGS: ClassVar[dict[str, float | None]] = {"pull": 0.0, "temperature": None}  # name: minimum (None: > 0)
    steps: int = 300
    lr: float = 0.01
    bias: bool = False

    def __call__(self, x, targets, rooms, weights, settings, queries) -> Tensor:
        _check(self, settings)
        w, s = _problems(weights, settings)
        table = fit_table(x, targets, rooms, w, s["temperature"], s["pull"], self.steps, self.lr, self.bias)
        return table.logits(queries).view(len(weights), -1, len(queries), len(rooms))


@dataclass
class Wise:
    """WiSE-FT: the table fine-tuned without a pull (``steps`` of Adam), then ``W0 + alpha (W - W0)``;
    settings ``alpha`` and ``temperature``. One fit per (round, temperature) serves every alpha."""

    METHOD: ClassVar[str] = "wise"
    SETTINGS: ClassVar[dict[str, float | None]] = {"alpha": 0.0, "temperature": None}
    steps: int = 300
    lr: float = 0.01
    bias: bool = False

    def __call__(self, x, targets, rooms, weights, settings, queries) -> Tensor:
        _check(self, settings)
        temperatures, which = torch.unique(settings["temperature"].float(), return_inverse=True)
        w, s = _problems(weights, {"temperature": temperatures})
        table = fit_table(x, targets, rooms, w, s["temperature"], torch.zeros(len(w)), self.steps, self.lr, self.bias)
        grid, per_round = len(settings["alpha"]), len(temperatures)
        # problem (round f, candidate g) reads the fit of (f, its temperature)
        fits = (torch.arange(len(weights))[:, None] * per_round + which[None, :]).flatten()
        chosen = replace(table, delta=table.delta[fits], bias=table.bias[fits], temperature=table.temperature[fits])
        scores = chosen.interpolated(settings["alpha"].float().repeat(len(weights))).logits(queries)
        return scores.view(len(weights), grid, len(queries), len(rooms))


@dataclass
class Cache:
    """Tip-Adapter's training-free cache (:mod:`cg.model.cache`): settings ``alpha``, ``beta``, ``temperature``."""

    METHOD: ClassVar[str] = "cache"
    SETTINGS: ClassVar[dict[str, float | None]] = {"alpha": 0.0, "beta": 0.0, "temperature": None}

    def __call__(self, x, targets, rooms, weights, settings, queries) -> Tensor:
        _check(self, settings)
        w, s = _problems(weights, settings)
        scores = cache_logits(queries, x, targets, rooms, w, s["alpha"], s["beta"], s["temperature"])
        return scores.view(len(weights), -1, len(queries), len(rooms))
