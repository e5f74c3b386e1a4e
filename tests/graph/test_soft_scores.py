"""Soft scores, best room and agreement on hand-made Housekeep-style rankings."""
from __future__ import annotations

import numpy as np
import pytest

from cg.graph.soft_scores import agreement_mask, agreement_with, best_room, soft_scores

# 3 receptacles (rooms 0, 0, 1; room 2 has none), 2 objects, 4 annotators
RANKS = np.array(
    [
        [[1, 2, 1, 1], [0, 0, 0, 0]],  # agreement 1.0, 1.0
        [[-1, 0, 0, 2], [3, 3, 0, 0]],  # agreement 0.5, 0.5
        [[-2, -2, -1, 0], [1, 1, 1, -1]],  # agreement 0.75, 0.75
    ]
)
RECEP_ROOM = np.array([0, 0, 1])


def test_soft_scores_hand_computed() -> None:
    pos, neg = soft_scores(RANKS, RECEP_ROOM, 3)
    # room 0 = mean(recep 0, recep 1); recep 0 obj 0: (1 + 1/2 + 1 + 1) / 4 = 0.875, recep 1: (1/2) / 4
    np.testing.assert_allclose(pos, [[(0.875 + 0.125) / 2, 0.0, 0.0], [(1 / 6) / 2, 0.75, 0.0]])
    np.testing.assert_allclose(neg, [[0.25 / 2, 0.5, 0.0], [0.0, 0.25, 0.0]])


def test_agreement_filter_zeroes_contribution_but_keeps_count() -> None:
    pos, neg = soft_scores(RANKS, RECEP_ROOM, 3, min_agreement=0.75)
    np.testing.assert_allclose(pos, [[0.875 / 2, 0.0, 0.0], [0.0, 0.75, 0.0]])
    np.testing.assert_allclose(neg, [[0.0, 0.5, 0.0], [0.0, 0.25, 0.0]])
    pos, neg = soft_scores(RANKS, RECEP_ROOM, 3, min_agreement=0.8)
    np.testing.assert_allclose(pos, [[0.875 / 2, 0.0, 0.0], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(neg, 0.0)


def test_agreement_mask_values() -> None:
    np.testing.assert_array_equal(agreement_mask(RANKS, 0.75), [[True, True], [False, False], [True, True]])
    # 1.0, the top of the range, keeps the unanimous pairs only
    np.testing.assert_array_equal(agreement_mask(RANKS, 1.0), [[True, True], [False, False], [False, False]])


def _reference(ranks: np.ndarray, recep_room: np.ndarray, n_rooms: int, min_agreement: float | None) -> tuple:
    n_recep, n_obj, n_ann = ranks.shape
    pos, neg = np.zeros((n_obj, n_rooms)), np.zeros((n_obj, n_rooms))
    for o in range(n_obj):
        for room in range(n_rooms):
            receps = [r for r in range(n_recep) if recep_room[r] == room]
            p_sum = n_sum = 0.0
            for r in receps:
                votes = ranks[r, o]
                top = max(sum(np.sign(v) == s for v in votes) for s in (-1, 0, 1)) / n_ann
                if min_agreement is not None and top < min_agreement:
                    continue
                p_sum += sum(1 / v for v in votes if v > 0) / n_ann
                n_sum += sum(1 / -v for v in votes if v < 0) / n_ann
            if receps:
                pos[o, room], neg[o, room] = p_sum / len(receps), n_sum / len(receps)
    return pos, neg


@pytest.mark.parametrize("min_agreement", [None, 0.6])
def test_matches_loop_reference(min_agreement: float | None) -> None:
    rng = np.random.default_rng(0)
    ranks = rng.integers(-4, 5, size=(12, 7, 5))
    recep_room = rng.integers(0, 4, size=12)
    recep_room[recep_room == 3] = 2  # room 3 stays empty
    pos, neg = soft_scores(ranks, recep_room, 4, min_agreement)
    ref_pos, ref_neg = _reference(ranks, recep_room, 4, min_agreement)
    np.testing.assert_allclose(pos, ref_pos)
    np.testing.assert_allclose(neg, ref_neg)
    assert (pos[:, 3] == 0).all() and (neg[:, 3] == 0).all()


def test_paper_shape_range() -> None:
    rng = np.random.default_rng(1)
    ranks = rng.integers(-10, 11, size=(128, 269, 10))
    pos, neg = soft_scores(ranks, rng.integers(0, 17, size=128), 17)
    assert pos.shape == neg.shape == (269, 17)
    assert (pos >= 0).all() and (pos <= 1).all() and (neg >= 0).all() and (neg <= 1).all()


def test_best_room() -> None:
    np.testing.assert_array_equal(best_room(RANKS, RECEP_ROOM, 3), [0, 1])
    # with the filter, object 1 keeps no positive receptacle
    np.testing.assert_array_equal(best_room(RANKS, RECEP_ROOM, 3, min_agreement=0.8), [0, -1])


def test_best_room_takes_the_best_receptacle_not_the_room_total() -> None:
    # receptacle scores: room 0 has 1/2 and 1/2 (max 0.5, total 1.0), room 1 has 3/4 and 0 (max 0.75, mean
    # 0.375), room 2 has 0.6: the best receptacle is room 1's; the best total room 0's, the best mean room 2's
    ranks = np.array([[[2, 2]], [[2, 2]], [[1, 2]], [[0, 0]], [[1, 5]]])
    recep_room = np.array([0, 0, 1, 1, 2])
    np.testing.assert_array_equal(best_room(ranks, recep_room, 3), [1])
    pos, _ = soft_scores(ranks, recep_room, 3)  # the soft score is the room's mean
    np.testing.assert_allclose(pos, [[0.5, 0.375, 0.6]])


def test_best_room_ties_go_to_lowest_room_and_all_zero_is_minus_one() -> None:
    ranks = np.array([[[1, 1], [0, -1]], [[1, 1], [0, 0]]])  # receptacles in rooms 1 and 0
    np.testing.assert_array_equal(best_room(ranks, np.array([1, 0]), 2), [0, -1])


def test_agreement_with() -> None:
    report = agreement_with(np.array([0, 1, -1, 2]), np.array([0, 2, 1, 2]))
    assert report == {
        "n": 4,
        "agree": 2,
        "disagree": 1,
        "no_positive": 1,
        "fraction": 0.5,
        "fraction_with_positive": pytest.approx(2 / 3),
    }


def test_agreement_with_as_many_disagreeing_as_agreeing() -> None:
    report = agreement_with(np.array([0, 1, -1]), np.array([0, 2, 1]))  # 1 agrees, 1 disagrees, 1 has none
    assert (report["agree"], report["disagree"], report["fraction_with_positive"]) == (1, 1, 0.5)


def test_agreement_with_empty_and_bad_shapes() -> None:
    assert agreement_with(np.array([], dtype=int), np.array([], dtype=int))["fraction"] == 0.0
    none_positive = agreement_with(np.array([-1, -1]), np.array([0, 1]))
    assert (none_positive["no_positive"], none_positive["fraction_with_positive"]) == (2, 0.0)
    with pytest.raises(ValueError, match="same"):
        agreement_with(np.array([0, 1]), np.array([0]))


def test_input_validation() -> None:
    with pytest.raises(ValueError, match="n_annotators"):
        soft_scores(RANKS[..., 0], RECEP_ROOM, 3)
    with pytest.raises(ValueError, match="recep_room"):
        soft_scores(RANKS, np.array([0, 1]), 3)
    with pytest.raises(ValueError, match="0..1"):
        best_room(RANKS, np.array([0, 1, 2]), 2)
    with pytest.raises(ValueError, match="0..2"):
        soft_scores(RANKS, np.array([-1, 0, 1]), 3)
    with pytest.raises(ValueError, match="n_annotators>=1"):
        soft_scores(RANKS[..., :0], RECEP_ROOM, 3)
    with pytest.raises(ValueError, match="n_rooms must be >= 1, got 0"):
        best_room(RANKS, RECEP_ROOM, 0)
    assert soft_scores(RANKS[..., :1], np.zeros(3, dtype=int), 1)[0].shape == (2, 1)  # the smallest valid input
    with pytest.raises(ValueError, match="integers"):
        soft_scores(RANKS.astype(float), RECEP_ROOM, 3)
    for bad in (0.0, 1.5):
        with pytest.raises(ValueError, match="min_agreement"):
            soft_scores(RANKS, RECEP_ROOM, 3, min_agreement=bad)
