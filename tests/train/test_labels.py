"""The label sources on the real annotations: what they give, and that they read only the objects asked for."""
import dataclasses
import re

import numpy as np
import pytest
import torch

from cg import data
from cg.errors import ConfigError
from cg.graph.soft_scores import best_room, soft_scores
from cg.train.labels import HousekeepSoft, HousekeepTop, MixedLabels, ReleasedLabels


@pytest.fixture
def asked(real_data):
    names = data.objects()[::7]  # 39 objects
    rooms = data.rooms()
    truth = data.ground_truth()
    return names, torch.tensor([rooms.index(truth[n]) for n in names])


def full_annotation_rooms(names):
    notes, rooms = data.housekeep_annotations(), data.rooms()
    recep_room = np.array([rooms.index(r) for r, _ in notes.receptacles])
    rows = [notes.objects.index(n) for n in names]
    pos, _ = soft_scores(notes.ranks, recep_room, len(rooms))
    return best_room(notes.ranks, recep_room, len(rooms))[rows], pos[rows]


def test_released_labels_are_one_hot_truth(asked):
    names, room = asked
    assert torch.equal(ReleasedLabels()(names, room, 17), torch.eye(17)[room])


def test_housekeep_labels_follow_the_annotations(asked):
    names, room = asked
    top, pos = full_annotation_rooms(names)
    assert torch.equal(HousekeepTop()(names, room, 17).argmax(dim=1), torch.as_tensor(top))
    soft = HousekeepSoft()(names, room, 17)
    assert torch.allclose(soft.sum(dim=1), torch.ones(len(names)))
    assert torch.allclose(soft, torch.as_tensor(pos / pos.sum(axis=1, keepdims=True), dtype=torch.float32))
    # the annotations are not the released truth: a source that returned the truth would fail here
    assert (torch.as_tensor(top) != room).float().mean() > 0.5


@pytest.mark.parametrize("weight", [0.25, 1.0])
def test_mixed_labels_are_the_released_room_softened_by_the_annotations(weight, asked):
    names, room = asked
    mixed = MixedLabels(housekeep_weight=weight)(names, room, 17)
    soft = HousekeepSoft()(names, room, 17)
    assert torch.allclose(mixed, (1 - weight) * torch.eye(17)[room] + weight * soft)
    assert torch.allclose(mixed.sum(dim=1), torch.ones(len(names)))
    if weight < 0.5:  # the released room stays the most likely ...
        assert torch.equal(mixed.argmax(dim=1), room)
    else:  # ... which the soft scores alone give up where the annotators disagree with the release
        assert not torch.equal(mixed.argmax(dim=1), room)
    assert torch.equal(MixedLabels(housekeep_weight=0.0)(names, room, 17), torch.eye(17)[room])


@pytest.mark.parametrize("source", [HousekeepTop(), HousekeepSoft(), MixedLabels()], ids=["top", "soft", "mixed"])
def test_housekeep_labels_read_only_the_objects_asked_for(source, asked, monkeypatch):
    names, room = asked
    before = source(names, room, 17)
    notes = data.housekeep_annotations()
    others = [i for i, n in enumerate(notes.objects) if n not in set(names)]
    scrambled = notes.ranks.copy()
    scrambled[:, others, :] = np.random.default_rng(0).integers(-9, 9, size=scrambled[:, others, :].shape)
    monkeypatch.setattr(data, "housekeep_annotations", lambda: dataclasses.replace(notes, ranks=scrambled))
    assert torch.equal(source(names, room, 17), before)
    asked_rows = [notes.objects.index(n) for n in names[:5]]
    scrambled[:, asked_rows, :] = -scrambled[:, asked_rows, :]  # the objects asked for do matter
    assert not torch.equal(source(names, room, 17), before)


@pytest.mark.parametrize("source, option", [(HousekeepTop(), "housekeep_top"), (HousekeepSoft(), "housekeep_soft"),
                                            (MixedLabels(), "mixed")], ids=["top", "soft", "mixed"])
def test_an_object_no_annotator_placed_anywhere_is_named(source, option, asked, monkeypatch):
    names, room = asked
    notes = data.housekeep_annotations()
    ranks = notes.ranks.copy()
    ranks[:, notes.objects.index(names[3]), :] = -1  # every receptacle ranked implausible by everyone
    monkeypatch.setattr(data, "housekeep_annotations", lambda: dataclasses.replace(notes, ranks=ranks))
    with pytest.raises(ConfigError, match=re.escape(f"labels={option}: objects ['{names[3]}'] have no positive")):
        source(names, room, 17)
