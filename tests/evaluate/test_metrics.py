import numpy as np
import pytest
from sklearn.metrics import average_precision_score

from cg.evaluate import metrics


def one_hot(rows, n):
    truth = np.zeros((len(rows), n), dtype=bool)
    truth[np.arange(len(rows)), rows] = True
    return truth


def test_hand_computed_small_case():
    scores = np.array([[0.9, 0.5, 0.1], [0.2, 0.3, 0.8], [0.4, 0.6, 0.5]])
    truth = one_hot([0, 0, 2], 3)  # ranks 1, 3, 2
    np.testing.assert_allclose(metrics.average_precision(scores, truth), [1.0, 1 / 3, 1 / 2])
    np.testing.assert_allclose(metrics.hit_at_k(scores, truth, 1), [1, 0, 0])
    np.testing.assert_allclose(metrics.hit_at_k(scores, truth, 2), [1, 0, 1])
    np.testing.assert_allclose(metrics.reciprocal_rank(scores, truth), [1, 1 / 3, 1 / 2])
    summary = metrics.summarize(scores, truth)
    assert summary["mAP"] == pytest.approx((1 + 1 / 3 + 1 / 2) / 3)
    assert summary["hit1"] == pytest.approx(1 / 3) and summary["n_objects"] == 3


def test_the_summary_cuts_its_hits_at_one_three_and_five():
    # room j ranks j + 1 in every row; the true rooms rank 1, 3, 4, 5 and 6
    ranks = np.array([1, 3, 4, 5, 6])
    scores = np.tile(np.arange(8, 0, -1) / 10, (len(ranks), 1))
    summary = metrics.summarize(scores, one_hot(ranks - 1, 8))
    assert (summary["hit1"], summary["hit3"], summary["hit5"]) == pytest.approx((1 / 5, 2 / 5, 4 / 5))
    assert summary["mrr"] == pytest.approx(np.mean(1 / ranks))


def test_average_precision_matches_sklearn_on_random_inputs():
    rng = np.random.default_rng(0)
    for _ in range(20):
        # rounded scores create ties, several positives per row exercise the general case
        scores = rng.normal(size=(15, 17)).round(1)
        truth = rng.random((15, 17)) < 0.2
        truth[np.arange(15), rng.integers(0, 17, 15)] = True
        expected = [average_precision_score(t, s) for s, t in zip(scores, truth)]
        np.testing.assert_allclose(metrics.average_precision(scores, truth), expected)


def test_tie_policies_on_a_full_tie():
    scores = np.zeros((1, 4))  # an all-zero GloVe row: every room ties
    truth = one_hot([2], 4)
    assert metrics.average_precision(scores, truth)[0] == pytest.approx(0.25)
    assert metrics.hit_at_k(scores, truth, 1, "expected")[0] == pytest.approx(0.25)
    assert metrics.hit_at_k(scores, truth, 3, "expected")[0] == pytest.approx(0.75)
    assert metrics.hit_at_k(scores, truth, 1, "pessimistic")[0] == 0
    assert metrics.hit_at_k(scores, truth, 4, "pessimistic")[0] == 1
    assert metrics.hit_at_k(scores, truth, 1, "optimistic")[0] == 1
    assert metrics.hit_at_k(scores, truth, 2, "index")[0] == 0 and metrics.hit_at_k(scores, truth, 3, "index")[0] == 1
    assert metrics.reciprocal_rank(scores, truth, "expected")[0] == pytest.approx((1 + 1 / 2 + 1 / 3 + 1 / 4) / 4)
    assert metrics.reciprocal_rank(scores, truth, "pessimistic")[0] == pytest.approx(1 / 4)


def test_partial_tie_expected_hit():
    scores = np.array([[0.9, 0.5, 0.5, 0.5, 0.1]])
    truth = one_hot([3], 5)  # one room above, tied with two others: positions 2..4
    assert metrics.hit_at_k(scores, truth, 2)[0] == pytest.approx(1 / 3)
    assert metrics.hit_at_k(scores, truth, 3)[0] == pytest.approx(2 / 3)
    assert metrics.truth_ranks(scores, truth)[0][0] == 1 and metrics.truth_ranks(scores, truth)[1][0] == 3
    # rank 2 at best, 4 at worst, 3 by room order (rooms 1, 2, 3 tie; the truth is the third of them)
    for policy, rank in (("optimistic", 2), ("pessimistic", 4), ("index", 4)):
        assert [metrics.hit_at_k(scores, truth, k, policy)[0] for k in range(1, 6)] == [float(k >= rank) for k in range(1, 6)]
        assert metrics.reciprocal_rank(scores, truth, policy)[0] == pytest.approx(1 / rank), policy
    assert metrics.reciprocal_rank(scores, truth)[0] == pytest.approx((1 / 2 + 1 / 3 + 1 / 4) / 3)


def test_expected_policy_is_the_mean_over_random_tie_orders():
    rng = np.random.default_rng(1)
    scores = rng.integers(0, 3, size=(30, 6)).astype(float)
    truth = one_hot(rng.integers(0, 6, 30), 6)
    hits = []
    for _ in range(3000):
        jitter = scores + rng.random(scores.shape) * 1e-3  # a random order within each tie
        hits.append(metrics.hit_at_k(jitter, truth, 2, "index"))
    np.testing.assert_allclose(np.mean(hits, axis=0), metrics.hit_at_k(scores, truth, 2), atol=0.05)


def test_index_policy_breaks_ties_by_room_order_at_17_rooms():
    # numpy's default argsort is not stable beyond 16 elements; on this row it reorders the tied rooms
    row = [2.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 1.0, 2.0, 1.0, 1.0, 2.0, 2.0, 1.0]
    scores = np.array([row] * 17)
    truth = np.eye(17, dtype=bool)  # row r: the truth is room r
    # the rule by hand: 1 + rooms scoring more + tied rooms with a lower index
    rank = [1 + sum(s > row[r] for s in row) + sum(s == row[r] for s in row[:r]) for r in range(17)]
    for k in (1, 2, 3, 5, 8):
        np.testing.assert_array_equal(metrics.hit_at_k(scores, truth, k, "index"), [float(x <= k) for x in rank])
    np.testing.assert_allclose(metrics.reciprocal_rank(scores, truth, "index"), [1 / x for x in rank])


def test_confusion_counts_top1():
    scores = np.array([[0.9, 0.1], [0.8, 0.2], [0.1, 0.9]])
    truth = one_hot([0, 1, 1], 2)
    np.testing.assert_array_equal(metrics.confusion(scores, truth), [[1, 0], [1, 1]])


@pytest.mark.parametrize("bad, message", [
    (dict(scores=np.ones((2, 3)), truth=np.zeros((2, 3), bool)), "no positive"),
    (dict(scores=np.ones((2, 3)), truth=np.ones((3, 3), bool)), "same"),
    (dict(scores=np.full((1, 2), np.nan), truth=np.eye(2, dtype=bool)[:1]), "NaN"),
    (dict(scores=np.array([[0.5, np.inf]]), truth=np.eye(2, dtype=bool)[:1]), "inf"),
    (dict(scores=np.ones(3), truth=np.array([True, False, False])), "same"),  # a row, not an (N, R) matrix
    (dict(scores=np.ones((2, 3)), truth=np.array([[True, False, False], [False, False, False]])), r"rows \[1\]"),
])
def test_bad_input_is_named(bad, message):
    with pytest.raises(ValueError, match=message):
        metrics.average_precision(**bad)


def test_rank_metrics_need_one_true_room():
    with pytest.raises(ValueError, match="exactly one"):
        metrics.hit_at_k(np.ones((1, 3)), np.array([[True, True, False]]), 1)
    with pytest.raises(ValueError, match="exactly one"):  # one bad row among good ones
        metrics.reciprocal_rank(np.ones((2, 3)), np.array([[True, False, False], [False, True, True]]))
    with pytest.raises(ValueError, match="ties="):
        metrics.hit_at_k(np.ones((1, 3)), np.array([[True, False, False]]), 1, "random")
