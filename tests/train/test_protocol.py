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
    for folds, fold, message in ((2, 0, r"folds=2: expected an integer >= 3"),
                                 (11, 0, r"folds=11: expected at most one fold per object"),
                                 (5, -1, r"fold=-1: expected 0 <= fold < folds=5"), (5, 5, r"fold=5: expected 0 <= fold < folds=5")):
        with pytest.raises(ValueError, match=message):
            UnseenObjects(folds=folds, fold=fold)(features(10, 1))
    for folds, fold, sizes in ((3, 0, (3, 4, 3)), (10, 9, (8, 1, 1)), (5, 4, (6, 2, 2))):  # the limits are valid
        split = UnseenObjects(folds=folds, fold=fold)(features(10, 1))
        assert (len(split.train), len(split.test), len(split.val)) == sizes


def test_folds_follow_the_seed_and_take_the_next_fold_for_validation():
    f = features(12, 1)
    folds = [UnseenObjects(folds=4, fold=k, seed=2)(f) for k in range(4)]
    for k, split in enumerate(folds):
        assert torch.equal(split.val, folds[(k + 1) % 4].test)  # validation is fold k + 1
        assert sorted(split.train.tolist()) == sorted(set(range(12)) - set(split.val.tolist()) - set(split.test.tolist()))
    assert not torch.equal(folds[0].test, UnseenObjects(folds=4, fold=0, seed=3)(f).test)


def test_an_empty_part_is_an_error(real_data, data_mirror):
    names = reference.split(data_mirror)["train"][:2] + reference.split(data_mirror)["test"][:1]
    f = NodeFeatures(torch.zeros(3, 2), torch.arange(3), [None] * 3, torch.zeros(3, 2), torch.zeros(3, 2),
                     names, ["a", "b", "c"], "test")
    with pytest.raises(ValueError, match=r"protocol=unseen: no \['val'\] nodes among the 3 objects"):
        UnseenObjects()(f)


def test_seen_split_is_15_5_10_per_object_and_seeded():
    f = features(6, 30)
    split = SeenImages(seed=3)(f)
    for part, size in zip((split.train, split.val, split.test), (15, 5, 10)):
        assert torch.equal(torch.bincount(f.node_object[part], minlength=6), torch.full((6,), size))
    again = SeenImages(seed=3)(f)
    assert torch.equal(split.test, again.test)
    assert not torch.equal(split.test, SeenImages(seed=4)(f).test)


def test_seen_needs_image_nodes():
    for per_object in (1, 2):
        with pytest.raises(ValueError, match="features=images"):
            SeenImages()(features(5, per_object))


@pytest.mark.parametrize("n, sizes", [(3, (1, 1, 1)), (4, (2, 1, 1)), (6, (3, 1, 2)), (10, (5, 2, 3)), (30, (15, 5, 10))])
def test_seen_cut_keeps_an_image_in_every_part(n, sizes):
    split = SeenImages()(features(2, n))
    f = features(2, n)
    for part, size in zip((split.train, split.val, split.test), sizes):
        assert torch.bincount(f.node_object[part], minlength=2).tolist() == [size, size]
    assert sorted(torch.cat([split.train, split.val, split.test]).tolist()) == list(range(2 * n))


def test_seen_cut_of_objects_with_fewer_images():
    cut = SeenImages()._cut
    assert [len(p) for p in cut(torch.arange(2))] == [1, 0, 1]  # two images: train and test
    assert [len(p) for p in cut(torch.arange(1))] == [1, 0, 0]
    # a ratio whose share rounds to no image still keeps one in every part
    assert [len(p) for p in SeenImages(ratio=(10, 10, 1))._cut(torch.arange(3))] == [1, 1, 1]
    assert [len(p) for p in SeenImages(ratio=(10, 1, 10))._cut(torch.arange(3))] == [1, 1, 1]


@pytest.mark.parametrize("split, message", [
    (lambda: SeenImages(seed=-1), r"protocol.split.seed=-1: expected an integer >= 0"),
    (lambda: SeenImages(seed=True), r"protocol.split.seed=True: expected an integer"),
    (lambda: UnseenObjects(folds=5, seed=1.5), r"protocol.split.seed=1.5: expected an integer"),
    (lambda: SeenImages(ratio=(15, 0, 10)), r"ratio=\[15, 0, 10\]: expected three positive integers"),
    (lambda: SeenImages(ratio=(15.0, 5, 10)), r"ratio=\[15.0, 5, 10\]: expected three positive integers"),
    (lambda: SeenImages(ratio=(15, 5)), r"ratio=\[15, 5\]: expected three positive integers"),
])
def test_split_settings_are_checked(split, message):
    with pytest.raises(ValueError, match=message):
        split()


def test_released_split_is_followed():
    f = features(2, 3, splits=["train", "val", "test"] * 2)
    split = SeenImages(use_released_split=True)(f)
    assert split.train.tolist() == [0, 3] and split.test.tolist() == [2, 5]


def test_the_defaults_are_fold_0_seed_0_and_the_papers_ratio():
    f = features(10, 30)
    assert torch.equal(UnseenObjects(folds=5)(f).test, UnseenObjects(folds=5, fold=0, seed=0)(f).test)
    default, explicit = SeenImages()(f), SeenImages(ratio=(15, 5, 10), seed=0, use_released_split=False)(f)
    assert all(torch.equal(getattr(default, p), getattr(explicit, p)) for p in ("train", "val", "test"))
