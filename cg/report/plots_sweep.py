"""A sweep study's figures as deterministic PNG bytes: ``optuna.visualization.matplotlib``'s optimization
history and contour, with the pruned trials, which both leave out, drawn over them in grey."""
from __future__ import annotations

import warnings
from collections.abc import Callable

import matplotlib
import optuna
from matplotlib import pyplot as plt
from matplotlib.axes import Axes
from matplotlib.ticker import NullFormatter
from optuna.trial import FrozenTrial, TrialState
from optuna.visualization.matplotlib import plot_contour, plot_optimization_history

from cg.evaluate.figures import png
from cg.sweep.spec import PRUNE_METRIC

PRUNED = {"marker": "x", "color": "grey", "s": 30, "zorder": 3}


def _png(draw: Callable[[], Axes], size: tuple[float, float]) -> bytes:
    """The PNG of the figure whose Axes ``draw()`` returns. Optuna draws through pyplot and switches it to
    its ggplot style: both stay inside an rc context (later figures keep their style, so the same data gives
    the same bytes whatever ran before), its ExperimentalWarning is silenced here only, and the figure is
    closed."""
    with warnings.catch_warnings(), matplotlib.rc_context():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        ax = draw()
        figure = ax.figure
        try:
            figure.set_size_inches(*size)
            figure.set_dpi(100)
            return png(figure)
        finally:
            plt.close(figure)


def pruned_trials(study: optuna.Study) -> list[FrozenTrial]:
    """The study's PRUNED trials that carry a value (their last reported ``val_mAP``)."""
    return [t for t in study.get_trials(deepcopy=False, states=(TrialState.PRUNED,)) if t.value is not None]


def _include(get: Callable, put: Callable, scale: str, values: list[float]) -> None:
    """Widen one axis' limits (``get``/``put``: e.g. ``ax.get_xlim``/``ax.set_xlim``) to hold ``values``,
    with a margin (8 % of the span on a linear axis, a factor 1.2 on a log one)."""
    low, high = get()
    if not values or (min(values) >= low and max(values) <= high):
        return
    low, high = min(low, *values), max(high, *values)
    put((low / 1.2, high * 1.2) if scale == "log" else (low - 0.08 * (high - low), high + 0.08 * (high - low)))


def history_png(study: optuna.Study, objective: str, title: str) -> bytes:
    """Optuna's optimization history (complete trials: ``objective`` and the best so far) with each pruned
    trial at its last ``val_mAP``; x: trial number."""
    def draw() -> Axes:
        ax = plot_optimization_history(study, target_name=objective)
        pruned = pruned_trials(study)
        ax.scatter([t.number for t in pruned], [t.value for t in pruned], label=f"pruned (last {PRUNE_METRIC})",
                   **PRUNED)
        ax.legend(loc="best", fontsize="small")
        ax.set_title(title)
        return ax
    return _png(draw, (8, 4.2))


def contour_axes(study: optuna.Study, params: tuple[str, str], objective: str, title: str) -> Axes:
    """Optuna's contour of ``objective`` over two numeric params (complete trials, black dots), the pruned
    trials as grey crosses where they were; x: the first of the two in sorted order, as Optuna puts it.
    Draws through pyplot: call it inside :func:`_png`'s context."""
    x, y = sorted(params)
    ax = plot_contour(study, params=list(params), target_name=objective)
    pruned = [t for t in study.get_trials(deepcopy=False, states=(TrialState.PRUNED,))
              if x in t.params and y in t.params]
    ax.scatter([t.params[x] for t in pruned], [t.params[y] for t in pruned], label="pruned", **PRUNED)
    # Optuna's axes span the complete trials; widen them so pruned trials outside that span show
    _include(ax.get_xlim, ax.set_xlim, ax.get_xscale(), [t.params[x] for t in pruned])
    _include(ax.get_ylim, ax.set_ylim, ax.get_yscale(), [t.params[y] for t in pruned])
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_minor_formatter(NullFormatter())  # a widened log axis labels every minor tick otherwise
    ax.legend(loc="best", fontsize="small")
    ax.set_title(title)
    return ax


def contour_png(study: optuna.Study, params: tuple[str, str], objective: str, title: str) -> bytes:
    """:func:`contour_axes` as PNG bytes."""
    return _png(lambda: contour_axes(study, params, objective, title), (6.4, 5))
