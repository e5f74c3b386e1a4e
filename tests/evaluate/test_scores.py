"""Score matrices and one evaluation's tables, on inputs small enough to check every cell by hand."""
import numpy as np
import pytest
import torch

from cg.evaluate.results import evaluate
from cg.evaluate.scores import cosine_scores, mean_by_object, ranking_scores


def test_cosine_scores_hand_values_and_an_all_zero_row():
    scores = cosine_scores(torch.tensor([[3.0, 4.0], [0.0, 0.0], [-2.0, 0.0], [0.03, 0.04]], dtype=torch.float64),
                           torch.tensor([[0.1, 0.0], [0.0, 2.0]]))
    assert scores.dtype == torch.float32
    torch.testing.assert_close(scores, torch.tensor([[0.6, 0.8], [0.0, 0.0], [-1.0, 0.0], [0.6, 0.8]]))


def test_mean_by_object_averages_each_objects_nodes():
    node_scores = torch.tensor([[1.0, 0.0], [0.0, 4.0], [3.0, 2.0], [0.5, 0.5], [2.0, 2.0]])
    means = mean_by_object(node_scores, torch.tensor([1, 0, 1, 2, 0]), 3)
    torch.testing.assert_close(means, torch.tensor([[1.0, 3.0], [2.0, 1.0], [0.5, 0.5]]))
    with pytest.raises(ValueError, match=r"objects \[1, 3\] have no node"):
        mean_by_object(node_scores[:2], torch.tensor([0, 2]), 4)


def test_ranking_scores_reproduce_the_ranking_and_tie_the_unranked_last():
    np.testing.assert_array_equal(ranking_scores([[2, 0], [1], []], 3), [[2, 0, 3], [0, 3, 0], [0, 0, 0]])


def test_an_evaluation_holds_every_table():
    rooms = ["bath", "kitchen", "lobby"]
    scores = np.array([[0.2, 0.7, 0.1], [0.5, 0.5, 0.0], [0.3, 0.3, 0.3]])
    truth = np.array([[False, True, False], [False, True, False], [True, False, False]])
    result = evaluate(scores, truth, ["cup", "pan", "towel"], rooms, "expected", ["a note"])
    table = result.per_object
    assert table["object"].tolist() == ["cup", "pan", "towel"]
    assert table["true_room"].tolist() == ["kitchen", "kitchen", "bath"]
    assert table["top_room"].tolist() == ["kitchen", "bath", "bath"]  # ties go to the lower room index
    np.testing.assert_allclose(table["ap"], [1.0, 0.5, 1 / 3])
    assert table["rank_best"].tolist() == [1, 1, 1] and table["rank_worst"].tolist() == [1, 2, 3]
    np.testing.assert_allclose(table["hit1"], [1.0, 0.5, 1 / 3])
    np.testing.assert_allclose(table["hit3"], [1.0, 1.0, 1.0])
    np.testing.assert_allclose(table["rr"], [1.0, 0.75, (1 + 1 / 2 + 1 / 3) / 3])
    assert result.ranked == "cup: [kitchen], bath, lobby\npan: bath, [kitchen], lobby\ntowel: [bath], kitchen, lobby\n"
    assert result.confusion.loc["kitchen"].tolist() == [1, 1, 0] and result.confusion.loc["bath"].tolist() == [1, 0, 0]
    assert list(result.confusion.columns) == rooms and result.notes == ["a note"]
    metrics = result.metrics
    assert metrics["mAP"] == pytest.approx((1 + 0.5 + 1 / 3) / 3) and metrics["n_objects"] == 3
    assert metrics["hit1"] == pytest.approx((1 + 0.5 + 1 / 3) / 3)
    assert (metrics["hit1_pessimistic"], metrics["hit1_optimistic"]) == pytest.approx((1 / 3, 1.0))
    assert metrics["hit1_index"] == pytest.approx(2 / 3) and metrics["hit3_pessimistic"] == 1.0
    assert metrics["mrr"] == pytest.approx((1 + 0.75 + 11 / 18) / 3)
