"""The store: round trip, validation, refusal of damaged files, atomic writes, synthetic stores."""
from __future__ import annotations

import dataclasses
import errno
import hashlib
import os
import re

import pytest
import torch
from safetensors.torch import save_file

from cg.features import FeatureError, ImageFeatures, read_store, synth_store, write_store
from cg.features.store import atomic_write_bytes

ROOMS = ["kitchen", "bathroom", "bedroom"]
OBJECT_ROOM = {"apple": "kitchen", "bowl": "kitchen", "towel": "bathroom", "soap": "bathroom", "pillow": "bedroom"}


def make_features(n: int = 4, d: int = 8) -> ImageFeatures:
    torch.manual_seed(0)
    return ImageFeatures(
        images=torch.randn(n, d), image_objects=["apple", "bowl"] * (n // 2),
        image_ids=[f"img/{i}.jpg" for i in range(n)],
        image_hashes=[hashlib.sha256(str(i).encode()).hexdigest() for i in range(n)],
        image_splits=["train", None] * (n // 2), rooms=torch.randn(2, d), room_names=["kitchen", "childs_room"],
        object_text=torch.randn(2, d), object_names=["apple", "bowl"], meta={"model": "x", "dim": d},
    )


def test_round_trip_keeps_every_field(tmp_path):
    features = make_features()
    write_store(tmp_path / "s.safetensors", features)
    back = read_store(tmp_path / "s.safetensors")
    for field in dataclasses.fields(ImageFeatures):
        original, loaded = getattr(features, field.name), getattr(back, field.name)
        assert torch.equal(original, loaded) if isinstance(original, torch.Tensor) else original == loaded


def test_empty_and_truncated_and_garbage_files_are_refused(tmp_path):
    write_store(tmp_path / "s.safetensors", make_features())
    data = (tmp_path / "s.safetensors").read_bytes()
    for name, content in {"truncated": data[: len(data) // 2], "empty": b"", "garbage": b"\x00junk" * 50}.items():
        path = tmp_path / f"{name}.safetensors"
        path.write_bytes(content)
        with pytest.raises(FeatureError, match=f"{name}.safetensors: not a readable feature store"):
            read_store(path)


def test_missing_store_names_the_path(tmp_path):
    with pytest.raises(FeatureError, match="nope.safetensors: no feature store"):
        read_store(tmp_path / "nope.safetensors")


def test_foreign_safetensors_file_is_refused(tmp_path):
    save_file({"images": torch.zeros(2, 3)}, tmp_path / "other.safetensors", metadata={"format": "something"})
    with pytest.raises(FeatureError, match="field 'format' is 'something'"):
        read_store(tmp_path / "other.safetensors")


def test_header_with_a_broken_field_names_it(tmp_path):
    features = make_features()
    header = {"format": "cg.features/1", "image_objects": "[", "image_ids": "[]", "image_hashes": "[]",
              "image_splits": "[]", "room_names": "[]", "object_names": "[]", "meta": "{}"}
    tensors = {"images": features.images, "rooms": features.rooms, "object_text": features.object_text}
    save_file(tensors, tmp_path / "bad.safetensors", metadata=header)
    with pytest.raises(FeatureError, match="field 'image_objects' is not valid JSON"):
        read_store(tmp_path / "bad.safetensors")


@pytest.mark.parametrize("change, message", [
    ({"images": torch.zeros(4, 8, dtype=torch.float64)}, "field 'images' is torch.float64"),
    ({"rooms": torch.zeros(2, 5)}, "feature widths differ"),
    ({"image_ids": ["a", "b", "c"]}, "field 'image_ids' has 3 entries, expected 4"),
    ({"image_ids": ["a", "a", "b", "c"]}, "field 'image_ids' repeats \\['a'\\]"),
    ({"image_hashes": ["xyz"] * 4}, "field 'image_hashes' has 'xyz'"),
    ({"image_splits": ["train", "dev", None, None]}, "field 'image_splits' has 'dev'"),
    ({"image_objects": ["apple", "pear", "apple", "bowl"]}, "names \\['pear'\\] missing from 'object_names'"),
    ({"object_names": ["apple", 3]}, "field 'object_names' holds 3"),
    ({"images": torch.full((4, 8), float("nan"))}, "field 'images' holds NaN"),
    ({"meta": {"dim": 9}}, "field 'meta.dim' is 9"),
    ({"meta": {"when": object()}}, "field 'meta' must be a JSON-serialisable dict"),
    ({"meta": ["model"]}, "field 'meta' is list, expected a dict"),
])
def test_invalid_features_are_not_written(tmp_path, change, message):
    path = tmp_path / "s.safetensors"
    with pytest.raises(FeatureError, match=message):
        write_store(path, dataclasses.replace(make_features(), **change))
    assert not path.exists() and not list(tmp_path.iterdir())


def test_atomic_write_keeps_the_old_file_when_writing_fails(tmp_path, monkeypatch):
    path = tmp_path / "s.safetensors"
    write_store(path, make_features())
    before = path.read_bytes()

    def fail(*_args):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr("os.fsync", fail)
    with pytest.raises(FeatureError, match=f"{path}: cannot write into {tmp_path} \\(No space left on device\\)"):
        atomic_write_bytes(path, b"new")
    assert path.read_bytes() == before and [p.name for p in tmp_path.iterdir()] == ["s.safetensors"]


def test_synth_store_clusters_objects_by_room_and_images_by_object(tmp_path):
    objects = list(OBJECT_ROOM)
    features = synth_store(tmp_path / "s.safetensors", objects, ROOMS, images_per_object=6, dim=64, seed=3,
                           splits=("train", "val", "test"), object_room=OBJECT_ROOM)
    assert features.images.shape == (30, 64) and features.rooms.shape == (3, 64)
    assert features.image_splits[:4] == ["train", "val", "test", "train"]
    loaded = read_store(tmp_path / "s.safetensors")
    assert torch.equal(loaded.images, features.images) and loaded.meta["object_room"] == OBJECT_ROOM
    text = features.object_text
    room_of = torch.tensor([ROOMS.index(OBJECT_ROOM[o]) for o in objects])
    assert (text @ features.rooms.T).argmax(dim=1).tolist() == room_of.tolist()
    image_object = torch.tensor([objects.index(o) for o in features.image_objects])
    assert torch.equal((features.images @ text.T).argmax(dim=1), image_object)


def test_synth_store_is_deterministic_and_checks_the_mapping(tmp_path):
    first = synth_store(tmp_path / "a.safetensors", ["apple", "bowl"], ROOMS, 2, 16, seed=1)
    second = synth_store(tmp_path / "b.safetensors", ["apple", "bowl"], ROOMS, 2, 16, seed=1)
    assert torch.equal(first.images, second.images) and first.image_splits == [None] * 4
    with pytest.raises(FeatureError, match="objects without a room \\['bowl'\\], rooms not in 'rooms' \\['attic'\\]"):
        synth_store(tmp_path / "c.safetensors", ["apple", "bowl"], ROOMS, 2, 16, seed=1,
                    object_room={"apple": "attic"})


def test_a_store_or_cache_folder_that_cannot_be_made_is_a_feature_error(tmp_path):
    (tmp_path / "a-file").write_text("")
    path = tmp_path / "a-file" / "cache" / "shard.safetensors"
    with pytest.raises(FeatureError, match=re.escape(f"{path}: cannot write into {path.parent} (Not a directory); "
                                                     "check paths.cache_dir (CG_CACHE_DIR)")):
        atomic_write_bytes(path, b"new")
