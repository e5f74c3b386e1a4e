"""selection=val|cv rounds, the candidate grid, and the label sources (on the real annotations)."""
import re

import numpy as np
import pytest
import torch

from cg.train.protocol import Split
from cg import data
from cg.errors import ConfigError
from cg.features.sources import ReleasedText
from cg.train.protocol import UnseenObjects
from cg.train.selection import (CategoryCrossValidation, CrossValidation, ValSelection, best, candidates,
                                split_objects)

# twelve objects, two nodes each (as image features would have): objects 0-5 train, 6-8 val, 9-11 test
NODE_OBJECT = torch.arange(12).repeat_interleave(2)
SPLIT = Split(torch.arange(0, 12), torch.arange(12, 18), torch.arange(18, 24))
TEST = {9, 10, 11}


def test_val_selection_fits_train_and_scores_val():
    plan = ValSelection()(SPLIT, NODE_OBJECT)
    (fitted, scored), = plan.rounds
    assert fitted.tolist() == [0, 1, 2, 3, 4, 5] and scored.tolist() == [6, 7, 8]
    assert plan.final.tolist() == fitted.tolist() and not plan.cv
    assert plan.known.tolist() == list(range(9))


@pytest.mark.parametrize("folds", [2, 3, 9])
def test_cv_folds_partition_train_and_val_and_never_hold_a_test_object(folds):
    plan = CrossValidation(folds=folds, seed=4)(SPLIT, NODE_OBJECT)
    assert len(plan.rounds) == folds and plan.cv
    scored = sorted(o for _, s in plan.rounds for o in s.tolist())
    assert scored == list(range(9))  # each train or val object left out exactly once
    for fitted, held in plan.rounds:
        assert not set(fitted.tolist()) & set(held.tolist())
        assert sorted(fitted.tolist() + held.tolist()) == list(range(9))
    assert plan.final.tolist() == list(range(9)) and plan.known.tolist() == list(range(9))
    assert not set(plan.known.tolist()) & TEST


def test_cv_folds_follow_the_seed():
    first, again, other = (CrossValidation(3, seed)(SPLIT, NODE_OBJECT) for seed in (0, 0, 1))
    assert [s.tolist() for _, s in first.rounds] == [s.tolist() for _, s in again.rounds]
    assert [s.tolist() for _, s in first.rounds] != [s.tolist() for _, s in other.rounds]


def test_cv_needs_as_many_objects_as_folds():
    with pytest.raises(ValueError, match="selection.folds=10"):
        CrossValidation(folds=10)(SPLIT, NODE_OBJECT)


@pytest.fixture(scope="module")
def text_split(real_data):
    features = ReleasedText("clip_RN50")()
    return features, {"housekeep": UnseenObjects()(features), "fold": UnseenObjects(folds=5, fold=2, seed=0)(features)}


@pytest.mark.parametrize("protocol", ["housekeep", "fold"])
def test_category_folds_hold_out_whole_categories_and_never_a_test_object(protocol, text_split):
    features, splits = text_split
    split, category = splits[protocol], data.object_categories()
    group = lambda objects: {category.get(features.objects[o], features.objects[o]) for o in objects.tolist()}
    test = set(split_objects(split, features.node_object)["test"].tolist())
    plan = CategoryCrossValidation(folds=5, seed=3)(split, features.node_object, features.objects)
    assert len(plan.rounds) == 5 and plan.cv and not set(plan.known.tolist()) & test
    scored = sorted(o for _, held in plan.rounds for o in held.tolist())
    assert scored == plan.final.tolist() == plan.known.tolist()  # each train or val object held out once
    assert len(scored) == len(features.objects) - len(test)
    for fitted, held in plan.rounds:
        assert len(held) and not group(fitted) & group(held)  # the reversed check (a shared category) would fail
        assert sorted(fitted.tolist() + held.tolist()) == scored


def test_category_folds_follow_the_seed_and_stay_near_balanced(text_split):
    features, splits = text_split
    held = lambda seed: [h.tolist() for _, h in CategoryCrossValidation(5, seed)(
        splits["housekeep"], features.node_object, features.objects).rounds]
    assert held(0) == held(0) and held(0) != held(1)
    sizes = [len(h) for h in held(1)]
    assert max(sizes) - min(sizes) <= 37  # at most the largest category (packaged_food) apart


def test_category_folds_need_as_many_categories_as_folds(text_split):
    features, splits = text_split  # Housekeep's train and val objects hold 10 categories
    CategoryCrossValidation(folds=10)(splits["housekeep"], features.node_object, features.objects)
    with pytest.raises(ConfigError, match=re.escape("selection.folds=11: expected 2 <= folds <= 10 (the categories")):
        CategoryCrossValidation(folds=11)(splits["housekeep"], features.node_object, features.objects)


def test_split_objects_are_the_objects_of_the_nodes():
    assert {k: v.tolist() for k, v in split_objects(SPLIT, NODE_OBJECT).items()} == {
        "train": [0, 1, 2, 3, 4, 5], "val": [6, 7, 8], "test": [9, 10, 11]}


def test_candidates_are_the_grid_in_order_and_a_number_fixes_a_key():
    grid = candidates({"pull": [1.0, 0.1], "temperature": 0.02, "beta": [1, 3]})
    assert grid == [{"pull": 1.0, "temperature": 0.02, "beta": 1.0}, {"pull": 1.0, "temperature": 0.02, "beta": 3.0},
                    {"pull": 0.1, "temperature": 0.02, "beta": 1.0}, {"pull": 0.1, "temperature": 0.02, "beta": 3.0}]
    for bad in ({"pull": []}, {"pull": ["a"]}, {"pull": [True]}):
        with pytest.raises(ValueError, match="method.search.pull"):
            candidates(bad)


def test_best_is_the_best_mean_and_the_first_among_ties():
    assert best(np.array([[0.1, 0.5, 0.3], [0.3, 0.3, 0.6]])) == 2
    assert best(np.array([[0.4, 0.4], [0.4, 0.4]])) == 0
