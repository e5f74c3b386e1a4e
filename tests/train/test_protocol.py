import pytest
import torch

from cg.features.sources import NodeFeatures
from cg.train.protocol import SeenImages, UnseenObjects
from tests import reference


def features(n_objects: int, per_object: int, splits=None) -> NodeFeatures:
    node_object = torch.arange(n_objects).repeat_interleave(per_object)
    names = [f"o{i}" for i in range(n_objects)]
    n = len(node_object)
    return NodeFeatures(torch.randn(n, 4), node_object, splits or [None] * n, torch.randn(3, 4),
                        torch.randn(n_objects, 4), names, ["a", "b", "c"], "test")


def test_housekeep_object_split(real_data, data_mirror):
    from cg import data

    # two nodes per object, in a shuffled object order: the split must follow names, not positions
    names = data.objects()[::-1]
    node_object = torch.arange(269).repeat(2)
    f = NodeFeatures(torch.zeros(538, 2), node_object, [None] * 538, torch.zeros(17, 2),
                     torch.zeros(269, 2), names, data.rooms(), "test")
    split = UnseenObjects()(f)
    assert split.sizes() == {"train": 220, "val": 54, "test": 264}
    for part, wanted in reference.split(data_mirror).items():
        nodes = getattr(split, part)
        assert sorted(names[i] for i in node_object[nodes].tolist()) == sorted(wanted * 2), part
        assert torch.equal(nodes, nodes.sort().values)
    parts = [set(p.tolist()) for p in (split.train, split.val, split.test)]
    assert set().union(*parts) == set(range(538)) and sum(map(len, parts)) == 538


def test_k_folds_partition_objects_and_never_leak():
    f = features(20, 3)
    tests = []
    for fold in range(5):
        split = UnseenObjects(folds=5, fold=fold, seed=1)(f)
        train_objects = set(f.node_object[split.train].tolist())
        test_objects = set(f.node_object[split.test].tolist())
        assert not train_objects & test_objects
        assert not set(f.node_object[split.val].tolist()) & (train_objects | test_objects)
        tests.append(test_objects)
    assert sorted(o for t in tests for o in t) == list(range(20))  # each object tested exactly once


def test_fold_values_are_checked():
    with pytest.raises(ValueError, match="folds=2"):
        UnseenObjects(folds=2)(features(10, 1))


def test_seen_split_is_15_5_10_per_object_and_seeded():
    f = features(6, 30)
    split = SeenImages(seed=3)(f)
    for part, size in zip((split.train, split.val, split.test), (15, 5, 10)):
        assert torch.equal(torch.bincount(f.node_object[part], minlength=6), torch.full((6,), size))
    again = SeenImages(seed=3)(f)
    assert torch.equal(split.test, again.test)
    assert not torch.equal(split.test, SeenImages(seed=4)(f).test)


def test_seen_needs_image_nodes():
    with pytest.raises(ValueError, match="features=images"):
        SeenImages()(features(5, 1))


def test_released_split_is_followed():
    f = features(2, 3, splits=["train", "val", "test"] * 2)
    split = SeenImages(use_released_split=True)(f)
    assert split.train.tolist() == [0, 3] and split.test.tolist() == [2, 5]
