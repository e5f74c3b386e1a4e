"""CLIPGraphs loaders against the mirror, and their validation of bad content."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

import cg.data.loaders as loaders
from cg.data import (
    EMBEDDING_NAMES,
    DataError,
    feature_file,
    ground_truth,
    ground_truth_matrix,
    housekeep_split,
    image_keys,
    object_categories,
    objects,
    released_checkpoint,
    rooms,
    text_embeddings,
)
from tests.data.conftest import serve

FEATURES = "clipgraphs/input_embeddings/val_27_input/val27_clip_ViT-H_14_features.npy"


def test_names(data_env: Path) -> None:
    assert len(objects()) == 269 and objects()[0] == "action_figure" and objects()[-1] == "xylitol_sweetener"
    assert len(rooms()) == 17 and rooms()[0] == "bathroom" and rooms()[-1] == "utility_room"


@pytest.mark.parametrize("lines, message", [
    (["sofa", "mug", "sofa", "lamp", "mug", "mug"], r"names \['mug', 'sofa'\] occur more than once"),
    (["sofa", "", "lamp"], r"lines \[2\] are blank"),
], ids=["repeated", "blank"])
def test_a_name_list_with_a_repeated_or_blank_name_is_refused(data_env: Path, monkeypatch: pytest.MonkeyPatch,
                                                               tmp_path: Path, lines, message) -> None:
    fake = tmp_path / "rooms.txt"
    fake.write_text("\n".join(lines) + "\n")
    serve(monkeypatch, loaders, loaders.ROOMS_FILE, fake)
    with pytest.raises(DataError, match=rf"clipgraphs/rooms.txt: {message}"):
        rooms()


def test_repeated_names_each_repeated_name_once_sorted() -> None:
    assert loaders.repeated(["a", "b", "c"]) == [] and loaders.repeated(["b", "a", "b", "a", "b"]) == ["a", "b"]


def test_ground_truth(data_env: Path) -> None:
    truth = ground_truth()
    assert list(truth) == objects() and set(truth.values()) <= set(rooms())
    matrix = ground_truth_matrix()
    assert matrix.shape == (269, 17) and matrix.dtype == bool
    assert (matrix.sum(axis=1) == 1).all()
    assert matrix[objects().index("bowl"), rooms().index(truth["bowl"])]
    assert matrix.sum(axis=0)[rooms().index("kitchen")] == 44


@pytest.mark.parametrize(
    ("name", "dim"), [("clip_ViT-H_14", 1024), ("clip_RN50", 1024), ("clip_convnext_base", 512), ("roberta", 512), ("glove", 512)]
)
def test_text_embeddings(data_env: Path, name: str, dim: int) -> None:
    object_rows, room_rows = text_embeddings(name)
    assert object_rows.shape == (269, dim) and room_rows.shape == (17, dim)
    assert object_rows.dtype == room_rows.dtype == torch.float32
    assert name in EMBEDDING_NAMES


def test_unknown_embedding_lists_valid_names() -> None:
    with pytest.raises(ValueError, match="clip_ViT-H_14, clip_RN50"):
        text_embeddings("clip_ViT-B_32")


def test_checkpoint_and_image_keys(data_env: Path) -> None:
    state = released_checkpoint()
    assert len(state) == 16 and state["conv1.lin.weight"].shape == (256, 1024) and state["fc3.weight"].shape == (128, 64)
    keys = image_keys()
    assert len(keys) == 2675 and keys[0] == ("apparel", "cloth", "test", "cloth_2")
    assert {key[1] for key in keys} <= set(objects())


def test_object_categories_are_the_image_keys_and_partition_housekeeps_split(data_env: Path) -> None:
    category = object_categories()
    assert len(category) == 268 and "guitar" not in category and len(set(category.values())) == 19
    assert category["cloth"] == "apparel"
    # what selection=cv_category rests on: Housekeep's train, val and test objects share no category
    parts = {part: {category[n] for n in names if n in category} for part, names in housekeep_split().items()}
    assert not parts["train"] & parts["val"] and not parts["train"] & parts["test"] and not parts["val"] & parts["test"]


@pytest.mark.parametrize("row, message", [
    (["toy", "cloth", "test", "cloth_99"], "object 'cloth' is in categories 'apparel' and 'toy', expected one"),
    (["toy", "flying_carpet", "test", "x"], r"objects \['flying_carpet'\] are not in clipgraphs/objects.txt"),
], ids=["two-categories", "unknown-object"])
def test_a_bad_category_row_is_named(data_env: Path, monkeypatch: pytest.MonkeyPatch, row, message) -> None:
    keys = image_keys()
    monkeypatch.setattr(loaders, "image_keys", lambda: [*keys, tuple(row)])
    with pytest.raises(DataError, match=message):
        object_categories()


def test_feature_files_are_not_mirrored(data_env: Path) -> None:
    with pytest.raises(DataError) as info:
        feature_file(FEATURES)
    assert FEATURES in str(info.value) and "--include-large" in str(info.value)
    with pytest.raises(ValueError, match="not a large feature file"):
        feature_file("clipgraphs/objects.txt")


@pytest.mark.parametrize("change, message", [
    (lambda names: names + ["flying_carpet"], r"not in clipgraphs/objects.txt: \['flying_carpet'\]; objects with no room: \[\]"),
    (lambda names: names[1:], r"not in clipgraphs/objects.txt: \[\]; objects with no room: \['action_figure'\]"),
], ids=["one-unknown", "one-missing"])
def test_ground_truth_with_only_an_unknown_or_only_a_missing_object(data_env: Path, monkeypatch: pytest.MonkeyPatch,
                                                                   tmp_path: Path, change, message) -> None:
    _fake_ground_truth(monkeypatch, tmp_path, {"kitchen": change(objects())})
    with pytest.raises(DataError, match=message):
        ground_truth()


def test_a_checkpoint_with_one_value_not_a_tensor_is_refused(data_env: Path, monkeypatch: pytest.MonkeyPatch,
                                                             tmp_path: Path) -> None:
    fake = tmp_path / "model2.pth"
    torch.save({"conv1.lin.weight": torch.zeros(2, 2), "note": "trained for 300 epochs"}, fake)
    serve(monkeypatch, loaders, loaders.CHECKPOINT_FILE, fake)
    with pytest.raises(DataError, match="model2.pth: expected a state dict of str -> Tensor, found dict"):
        released_checkpoint()


@pytest.mark.parametrize("value, message", [
    (torch.zeros(269), r"expected a \(269, d\) tensor, found \(269,\)"),
    (torch.zeros(268, 1024), r"expected a \(269, d\) tensor, found \(268, 1024\)"),
    ({"rows": torch.zeros(269, 1024)}, r"expected a \(269, d\) tensor, found dict"),
], ids=["1-d", "a-row-short", "not-a-tensor"])
def test_an_embedding_file_of_the_wrong_shape_is_named(data_env: Path, monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                                                       value, message) -> None:
    rel_path = "clipgraphs/input_embeddings/all_objs_clip_RN50.pt"
    torch.save(value, tmp_path / "objects.pt")
    serve(monkeypatch, loaders, rel_path, tmp_path / "objects.pt")
    with pytest.raises(DataError, match=rf"^{rel_path}: {message}"):
        text_embeddings("clip_RN50")


@pytest.mark.parametrize("row", [["toy", "cloth", "test"], ["toy", "cloth", "test", 7], "toy/cloth/test/x"],
                         ids=["three-fields", "a-number", "a-string"])
def test_an_image_key_row_that_is_not_four_strings_is_named(data_env: Path, monkeypatch: pytest.MonkeyPatch,
                                                            tmp_path: Path, row) -> None:
    keys = [list(key) for key in image_keys()]
    (tmp_path / "keys.json").write_text(json.dumps([*keys[:3], row]))
    serve(monkeypatch, loaders, loaders.KEYS_FILE, tmp_path / "keys.json")
    with pytest.raises(DataError, match=r"keys.json: row 3 is .*, expected 4 strings"):
        image_keys()


def _fake_ground_truth(monkeypatch: pytest.MonkeyPatch, tmp_path: Path, mapping: dict) -> None:
    """Serve ``mapping`` as all_obj_rel.npy; other files come from the real cache."""
    fake = tmp_path / "all_obj_rel.npy"
    np.save(fake, np.array(mapping, dtype=object), allow_pickle=True)
    serve(monkeypatch, loaders, loaders.GROUND_TRUTH_FILE, fake)


def test_ground_truth_object_in_two_rooms(data_env: Path, monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    mapping = {"kitchen": objects(), "bathroom": ["apple"]}
    _fake_ground_truth(monkeypatch, tmp_path, mapping)
    with pytest.raises(DataError, match="all_obj_rel.npy: object 'apple' is in rooms 'kitchen' and 'bathroom'"):
        ground_truth()


def test_ground_truth_unknown_room_and_missing_object(data_env: Path, monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    _fake_ground_truth(monkeypatch, tmp_path, {"attic": ["apple"]})
    with pytest.raises(DataError, match="room 'attic' is not in clipgraphs/rooms.txt"):
        ground_truth()
    _fake_ground_truth(monkeypatch, tmp_path, {"kitchen": objects()[1:] + ["flying_carpet"]})
    with pytest.raises(DataError, match=r"not in clipgraphs/objects.txt: \['flying_carpet'\]; objects with no room: \['action_figure'\]"):
        ground_truth()
