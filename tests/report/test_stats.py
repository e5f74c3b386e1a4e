"""The paired-test functions on arrays small enough to check by hand."""
import math

import numpy as np
import pandas as pd
import pytest
from scipy.stats import wilcoxon

from cg.report.significance import result_cells
from cg.report.stats import PairedTest, bootstrap_mean_ci, paired, paired_test, wilcoxon_signed_rank
from cg.report.unseen import _significant
from cg.report.unseen_cells import Versus


def test_paired_aligns_by_object_name_and_drops_unshared():
    a = pd.Series({"cup": 0.5, "apple": 1.0, "bowl": 0.25})
    b = pd.Series({"bowl": 0.5, "cup": 0.2, "drill": 1.0})
    x, y = paired(a, b)
    assert x.tolist() == [0.25, 0.5] and y.tolist() == [0.5, 0.2]  # bowl, cup


def test_wilcoxon_is_scipys_two_sided_and_undefined_without_differences():
    diff = np.array([0.3, -0.1, 0.2, 0.0, 0.4, -0.05])
    expected = wilcoxon(diff)
    assert wilcoxon_signed_rank(diff) == (float(expected.statistic), float(expected.pvalue))
    assert all(math.isnan(v) for v in wilcoxon_signed_rank(np.zeros(4)))


def test_bootstrap_is_seeded_and_brackets_the_mean():
    diff = np.array([0.1, 0.2, 0.3, -0.1, 0.5])
    low, high = bootstrap_mean_ci(diff, resamples=2000, seed=3)
    assert (low, high) == bootstrap_mean_ci(diff, resamples=2000, seed=3)
    assert low < diff.mean() < high
    assert bootstrap_mean_ci(np.full(3, 0.25)) == (0.25, 0.25)


def test_the_bootstrap_interval_has_the_level_asked_for_and_draws_every_pair():
    # 400 normal differences: the mean's 95 % interval is about +-1.96 standard errors, a 90 % one +-1.645
    diff = np.random.default_rng(7).normal(0.1, 1.0, 400)
    half_width = 1.96 * diff.std() / math.sqrt(len(diff))
    low, high = bootstrap_mean_ci(diff)
    assert (high - low) / 2 == pytest.approx(half_width, rel=0.05)
    low90, high90 = bootstrap_mean_ci(diff, level=0.90)
    assert (high90 - low90) / 2 == pytest.approx(half_width * 1.645 / 1.96, rel=0.05)
    # one non-zero pair, the first: resamples that skipped it would all have mean 0
    assert bootstrap_mean_ci(np.array([1.0] + [0.0] * 9))[1] > 0


def test_paired_test_counts_pairs_and_zeros():
    a = pd.Series({"a": 1.0, "b": 0.5, "c": 0.5, "d": 0.2})
    b = pd.Series({"a": 0.5, "b": 0.5, "c": 0.25, "d": 0.1, "e": 1.0})
    test = paired_test(a, b)
    assert (test.n, test.nonzero) == (4, 3)
    assert math.isclose(test.mean_diff, (0.5 + 0 + 0.25 + 0.1) / 4)
    assert paired_test(a, pd.Series({"z": 1.0})) is None


def _system(label: str, run: str):
    from cg.report.significance import System

    return System(label, pd.DataFrame({"run_id": [run]}), fill="")


def test_a_comparison_of_equal_scores_says_the_test_is_undefined():
    from cg.report.significance import Comparison, row

    same = pd.Series([0.5, 0.25, 1.0], index=["cup", "fork", "iron"])
    comparison = Comparison("H0", _system("A", "a"), _system("B", "b"), "test objects")
    cells, why = row(comparison, {("a",): (same, 1), ("b",): (same.copy(), 1)})
    assert why == "H0, A = A, B = B: every paired difference is zero, so the signed-rank test is undefined (W and p shown as -)."
    one_differs = same.copy()
    one_differs["cup"] = 0.4  # one non-zero difference: the test is defined
    assert row(comparison, {("a",): (same, 1), ("b",): (one_differs, 1)})[1] is None


def test_the_best_language_encoder_breaks_a_tie_by_the_order_listed():
    from cg.report.baselines import best_encoder

    runs = pd.DataFrame({"run_id": ["r1", "r2", "r3"], "params.method": "baseline", "params.seed": "0",
                         "params.encoder": ["rn50", "vit", "glove"], "metrics.test_mAP": [0.45, 0.45, 0.1]})
    assert best_encoder(runs, ("vit", "rn50", "glove")) == "vit"
    assert best_encoder(runs, ("rn50", "vit", "glove")) == "rn50"
    assert best_encoder(runs, ("glove",)) == "glove" and best_encoder(runs.iloc[0:0], ("vit",)) is None


def _paired(mean_diff: float, ci: tuple[float, float], p: float):
    return PairedTest(n=6, nonzero=5, mean_a=0.5 + mean_diff, mean_b=0.5, mean_diff=mean_diff, ci=ci, statistic=2.0, p=p)


@pytest.mark.parametrize("ci, excludes", [((0.1, 0.3), "yes"), ((-0.3, -0.1), "yes"), ((-0.1, 0.2), "no"),
                                          ((0.0, 0.2), "no")])
def test_the_interval_excludes_zero_only_when_both_ends_are_on_one_side(ci, excludes):
    cells = result_cells(_paired(0.1, ci, 0.01))
    assert cells["CI excludes 0"] == excludes and cells["95% CI of Δ"] == f"[{ci[0]:+.3f}, {ci[1]:+.3f}]"


@pytest.mark.parametrize("mean_diff, p, beats", [(0.01, 0.01, True), (0.0, 0.01, False), (-0.01, 0.01, False),
                                                 (0.01, 0.05, False)])
def test_beats_needs_a_positive_mean_gain_and_p_below_005(mean_diff, p, beats):
    assert _significant(Versus(_paired(mean_diff, (-0.1, 0.1), p), runs=5)) is beats
    assert not _significant(Versus(None, runs=0)) and not _significant(None)
