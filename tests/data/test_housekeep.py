"""Housekeep loaders against the mirror: orders, names and dropped rooms."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml
import pytest

from cg.data import (
    SCORE_NAMES,
    DataError,
    housekeep_annotations,
    housekeep_scores,
    housekeep_split,
    load_pickled_npy,
    objects,
    rooms,
)
import cg.data.housekeep as housekeep
from tests.data.conftest import serve

GLOVE_SCORES = "housekeep/all_scores/glove-cm/or_scores.npy"


def test_annotations(data_env: Path) -> None:
    annotations = housekeep_annotations()
    assert annotations.ranks.shape == (128, 269, 10) and annotations.ranks.dtype == np.int64
    assert annotations.objects == objects()
    assert len(annotations.receptacles) == 128 and annotations.receptacles[0] == ("bathroom", "bathtub")
    assert {room for room, _ in annotations.receptacles} == set(rooms())
    assert annotations.ranks.min() < 0 < annotations.ranks.max()


def test_split(data_env: Path) -> None:
    split = housekeep_split()
    assert {name: len(names) for name, names in split.items()} == {"train": 110, "val": 27, "test": 132}
    assert sorted(sum(split.values(), [])) == sorted(objects())


@pytest.mark.parametrize("name", SCORE_NAMES)
def test_scores_are_reindexed_to_our_orders(data_env: Path, name: str) -> None:
    result = housekeep_scores(name)
    assert result.scores.shape == (269, 17) and result.scores.dtype == np.float64
    assert result.dropped_rooms == (["salon", "lounge", "parlor"] if name == "zs-mlm" else [])
    raw = load_pickled_npy(data_env / f"housekeep/all_scores/{name}/or_scores.npy")
    spelled = {"set-top_box": "set-top box", "living_room": "living room"} if name == "roberta-cm" else {}
    row = list(raw["objects"]).index(spelled.get("set-top_box", "set-top_box"))
    column = list(raw["rooms"]).index(spelled.get("living_room", "living_room"))
    expected = raw["scores"][row, column]
    assert result.scores[objects().index("set-top_box"), rooms().index("living_room")] == expected


def test_unknown_score_name() -> None:
    with pytest.raises(ValueError, match="glove-cm, roberta-cm, zs-mlm"):
        housekeep_scores("bert")


@pytest.mark.parametrize("field, change, message", [
    ("ranks", lambda ranks: ranks[..., 0], r"field 'ranks' is int64 \(128, 269\), expected integers of shape"),
    ("ranks", lambda ranks: ranks.astype(float), r"field 'ranks' is float64 \(128, 269, 10\), expected integers"),
    ("room_receptacles", lambda items: ["bathroom bathtub", *items[1:]], r"entry 'bathroom bathtub' is not 'room\|rec"),
    ("room_receptacles", lambda items: ["attic|shelf", *items[1:]], r"entry 'attic\|shelf' is not 'room\|receptacle'"),
], ids=["2-d-ranks", "float-ranks", "no-bar", "unknown-room"])
def test_a_bad_annotation_field_is_named(data_env: Path, monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                                         field: str, change, message: str) -> None:
    raw = load_pickled_npy(data_env / housekeep.ANNOTATIONS_FILE)
    raw[field] = change(raw[field])
    fake = tmp_path / "data.npy"
    np.save(fake, np.array(raw, dtype=object), allow_pickle=True)
    serve(monkeypatch, housekeep, housekeep.ANNOTATIONS_FILE, fake)
    with pytest.raises(DataError, match=rf"^{housekeep.ANNOTATIONS_FILE}: .*{message}"):
        housekeep_annotations()


def test_scores_missing_a_room(data_env: Path, monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    fake = tmp_path / "or_scores.npy"
    payload = {"scores": np.zeros((269, 16)), "objects": objects(), "rooms": rooms()[1:]}
    np.save(fake, np.array(payload, dtype=object), allow_pickle=True)
    serve(monkeypatch, housekeep, GLOVE_SCORES, fake)
    with pytest.raises(DataError, match=r"or_scores.npy: field 'rooms' lacks \['bathroom'\]"):
        housekeep_scores("glove-cm")


def test_scores_of_an_object_we_do_not_know_are_refused(data_env: Path, monkeypatch: pytest.MonkeyPatch,
                                                        tmp_path: Path) -> None:
    fake = tmp_path / "or_scores.npy"
    payload = {"scores": np.zeros((270, 17)), "objects": [*objects(), "flying_carpet"], "rooms": rooms()}
    np.save(fake, np.array(payload, dtype=object), allow_pickle=True)
    serve(monkeypatch, housekeep, GLOVE_SCORES, fake)
    with pytest.raises(DataError, match=r"or_scores.npy: field 'objects' lacks \[\] and has unexpected \['flying_ca"):
        housekeep_scores("glove-cm")


def test_scores_without_one_field_are_refused(data_env: Path, monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    fake = tmp_path / "or_scores.npy"
    np.save(fake, np.array({"scores": np.zeros((269, 17)), "objects": objects()}, dtype=object), allow_pickle=True)
    serve(monkeypatch, housekeep, GLOVE_SCORES, fake)
    with pytest.raises(DataError, match=r"or_scores.npy: expected a dict with keys \['scores', 'objects', 'rooms'\], "
                                        r"found \['objects', 'scores'\]"):
        housekeep_scores("glove-cm")


def test_an_object_in_two_splits_is_refused(data_env: Path, monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    split = housekeep_split()
    moved = {**split, "val": [*split["val"], split["train"][0]]}  # in train and in val: twice, not more
    fake = tmp_path / "splits.yaml"
    fake.write_text(yaml.safe_dump({"objects": moved}))
    serve(monkeypatch, housekeep, housekeep.SPLITS_FILE, fake)
    with pytest.raises(DataError, match=rf"in two splits \['{split['train'][0]}'\], in none \[\]"):
        housekeep_split()


@pytest.mark.parametrize("text, message", [
    ("objects: !!python/object/apply:os.getpid []\n", "could not determine a constructor for the tag"),
    ("objects: [train\n", "while parsing a flow sequence"),
], ids=["python-tag", "unclosed"])
def test_a_split_file_that_is_not_plain_yaml_is_refused(data_env: Path, monkeypatch: pytest.MonkeyPatch,
                                                        tmp_path: Path, text: str, message: str) -> None:
    fake = tmp_path / "splits.yaml"
    fake.write_text(text)
    serve(monkeypatch, housekeep, housekeep.SPLITS_FILE, fake)
    with pytest.raises(DataError, match=rf"^housekeep/amt_data/splits.yaml: expected plain YAML \(.*{message}"):
        housekeep_split()
