"""Converting the released per-image features (nested dicts) into a store."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from cg.features import FeatureError, read_store
from cg.features.extract import compose_config
from cg.features.released import RELEASED_FILES, import_released, released_to_store

D = 6


def nested_features(seed: int = 0) -> dict:
    """[category][object][split][image_name] -> values of the shapes and types a release may hold."""
    generator = torch.Generator().manual_seed(seed)
    return {
        "kitchenware": {"bowl": {"train": {"bowl_1": torch.randn(D, generator=generator).half(),
                                           "bowl_2": torch.randn(1, D, generator=generator)},
                                 "test": {"bowl_3": np.ones(D, dtype=np.float32)}}},
        "fruit": {"apple": {"val": {"apple_1": torch.randn(D, generator=generator).double()}}},
    }


def text(names: list[str]) -> torch.Tensor:
    return torch.nn.functional.normalize(torch.randn(len(names), D), dim=1)


def test_nested_dict_becomes_one_row_per_image(tmp_path):
    nested = nested_features()
    features = released_to_store(nested, text(["kitchen", "pantry"]), ["kitchen", "pantry"],
                                 text(["apple", "bowl"]), ["apple", "bowl"], {"model": "ViT-H-14"})
    assert features.images.shape == (4, D) and features.images.dtype == torch.float32
    assert features.image_ids == ["kitchenware/bowl/train/bowl_1", "kitchenware/bowl/train/bowl_2",
                                  "kitchenware/bowl/test/bowl_3", "fruit/apple/val/apple_1"]
    assert features.image_objects == ["bowl", "bowl", "bowl", "apple"]
    assert features.image_splits == ["train", "train", "test", "val"]
    assert torch.equal(features.images[1], nested["kitchenware"]["bowl"]["train"]["bowl_2"][0])
    assert features.meta["model"] == "ViT-H-14" and features.meta["dim"] == D
    from cg.features import write_store
    write_store(tmp_path / "r.safetensors", features)
    assert read_store(tmp_path / "r.safetensors").image_hashes == features.image_hashes


@pytest.mark.parametrize("nested, message", [
    ({"fruit": {"pear": {"val": {"p": torch.zeros(D)}}}},
     "\\['fruit'\\]\\['pear'\\]\\['val'\\]\\['p'\\]: object 'pear'"),
    ({"fruit": {"apple": {"dev": {"a": torch.zeros(D)}}}}, "split 'dev' is not one of"),
    ({"fruit": {"apple": {"val": {"a": torch.zeros(D + 1)}}}}, "shape \\(7,\\), expected \\(6,\\)"),
    ({"fruit": {"apple": {"val": {"a": [0.0] * D}}}}, "found a list, expected a tensor"),
    ({"fruit": {"apple": ["val"]}}, "\\['fruit'\\]\\['apple'\\]: found a list, expected a dict keyed by split"),
    ({}, "holds no image features"),
])
def test_malformed_nested_dicts_name_the_leaf(nested, message):
    with pytest.raises(FeatureError, match=message):
        released_to_store(nested, text(["kitchen"]), ["kitchen"], text(["apple"]), ["apple"], {})


def test_import_released_reads_three_pickled_files_through_cg_data(real_data, tmp_path, monkeypatch):
    from cg import data

    names, dim = data.objects(), 1024
    files = {}
    for index, rel_path in enumerate(RELEASED_FILES):
        nested = {"group": {names[index]: {"test": {f"{names[index]}_1": torch.randn(dim).half()}}}}
        files[rel_path] = tmp_path / f"{index}.npy"
        np.save(files[rel_path], np.array(nested, dtype=object), allow_pickle=True)  # how the release was saved
    monkeypatch.setattr(data, "feature_file", lambda rel_path: files[rel_path])
    cfg = compose_config([f"paths.features_dir={tmp_path / 'features'}"])
    path, features = import_released(cfg)
    assert path.name == "ViT-H-14__laion2b_s32b_b79k__released.safetensors"
    store = read_store(path)
    assert store.images.shape == (3, dim) and store.image_objects == names[:3]
    assert store.rooms.shape == (17, dim) and store.object_text.shape == (269, dim)
    assert store.room_names == data.rooms() and store.meta["source"] == "released"


def test_import_released_refuses_other_backbones_and_repeated_objects(real_data, tmp_path, monkeypatch):
    with pytest.raises(FeatureError, match="ViT-H/14 only"):
        import_released(compose_config(["arch=rn50"]))
    from cg import data

    same = {"group": {"apple": {"test": {"apple_1": torch.zeros(1024)}}}}
    monkeypatch.setattr(data, "feature_file", lambda rel_path: tmp_path / "same.npy")
    np.save(tmp_path / "same.npy", np.array(same, dtype=object), allow_pickle=True)
    with pytest.raises(FeatureError, match="val27.*objects \\['apple'\\] are also in another released file"):
        import_released(compose_config([]))
