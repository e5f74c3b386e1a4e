"""Paired significance tests over objects: pure functions of per-object AP values."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

RESAMPLES = 10_000
SEED = 0
LEVEL = 0.95


@dataclass(frozen=True)
class PairedTest:
    """One comparison of system A against system B on the objects both were scored on."""

    n: int  # pairs (common objects)
    nonzero: int  # pairs with a non-zero difference: the ones the signed-rank test ranks
    mean_a: float
    mean_b: float
    mean_diff: float  # mean of A - B
    ci: tuple[float, float]  # bootstrap percentile interval of mean_diff
    statistic: float  # Wilcoxon's T: the smaller of the positive and the negative rank sums
    p: float  # two-sided


def paired(a: pd.Series, b: pd.Series) -> tuple[np.ndarray, np.ndarray]:
    """Two ``(n,)`` float arrays: ``a`` and ``b`` (Series indexed by object name) on their common objects, by name."""
    common = sorted(set(a.index) & set(b.index))
    return a.loc[common].to_numpy(dtype=float), b.loc[common].to_numpy(dtype=float)


def wilcoxon_signed_rank(diff: np.ndarray) -> tuple[float, float]:
    """Two-sided Wilcoxon signed-rank test of ``(n,)`` paired differences: (statistic, p-value).

    scipy's defaults made explicit: zero differences are dropped (``zero_method="wilcox"``), and the
    p-value is exact up to 50 pairs and the normal approximation above (``method="auto"``).
    NaN, NaN when no difference is non-zero (the test is undefined there).
    """
    if not np.any(diff != 0):
        return float("nan"), float("nan")
    from scipy.stats import wilcoxon  # ~0.6 s: only for a report with a pair to test

    result = wilcoxon(diff, alternative="two-sided", zero_method="wilcox", method="auto")
    return float(result.statistic), float(result.pvalue)


def bootstrap_mean_ci(diff: np.ndarray, resamples: int = RESAMPLES, seed: int = SEED, level: float = LEVEL) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of ``(n,)`` differences (n >= 1).

    Draws a ``(resamples, n)`` index matrix with replacement from ``numpy.random.default_rng(seed)``
    in one call, so the same inputs always give the same interval.
    """
    rng = np.random.default_rng(seed)
    means = diff[rng.integers(0, len(diff), size=(resamples, len(diff)))].mean(axis=1)
    tail = (1 - level) / 2
    low, high = np.quantile(means, [tail, 1 - tail])
    return float(low), float(high)


def paired_test(a: pd.Series, b: pd.Series) -> PairedTest | None:
    """Wilcoxon signed-rank test and bootstrap interval of A - B over common objects; None without any."""
    x, y = paired(a, b)
    if len(x) == 0:
        return None
    diff = x - y
    statistic, p = wilcoxon_signed_rank(diff)
    return PairedTest(len(diff), int(np.count_nonzero(diff)), float(x.mean()), float(y.mean()),
                      float(diff.mean()), bootstrap_mean_ci(diff), statistic, p)
