"""The restricted unpickler behind load_pickled_npy: what it loads and what it refuses."""
from __future__ import annotations

import io
import pickle
from pathlib import Path

import numpy as np
import pytest
import torch
from numpy.lib import format as npy_format

from cg.data import DataError, load_pickled_npy


def write_object_npy(path: Path, payload: bytes) -> Path:
    """An .npy file whose header announces a 0-d object array and whose body is ``payload``."""
    with open(path, "wb") as handle:
        npy_format.write_array_header_1_0(handle, {"descr": "|O", "fortran_order": False, "shape": ()})
        handle.write(payload)
    return path


class _WritesMarker:
    """Unpickling this calls Path.write_text(marker): a stand-in for arbitrary code execution."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple:
        return (Path.write_text, (self.marker, "pwned"))


def test_refuses_os_system_and_runs_nothing(tmp_path: Path) -> None:
    marker = tmp_path / "marker"
    # Hand-written protocol-0 pickle: os.system("touch <marker>").
    payload = b"cos\nsystem\n(S'touch " + str(marker).encode() + b"'\ntR."
    path = write_object_npy(tmp_path / "evil.npy", payload)
    with pytest.raises(DataError, match="refused global os.system") as info:
        load_pickled_npy(path)
    assert str(path) in str(info.value)
    assert not marker.exists()


def test_refuses_builtins_eval(tmp_path: Path) -> None:
    path = write_object_npy(tmp_path / "evil.npy", b"cbuiltins\neval\n(S'1+1'\ntR.")
    with pytest.raises(DataError, match="refused global builtins.eval"):
        load_pickled_npy(path)


def test_refuses_a_live_payload_inside_a_dict(tmp_path: Path) -> None:
    marker = tmp_path / "marker"
    payload = pickle.dumps(np.array({"scores": _WritesMarker(marker)}, dtype=object), protocol=4)
    pickle.loads(payload)  # the payload is live: an ordinary unpickler writes the marker
    assert marker.read_text() == "pwned"
    marker.unlink()
    with pytest.raises(DataError, match=r"refused global pathlib.Path.write_text"):
        load_pickled_npy(write_object_npy(tmp_path / "evil.npy", payload))
    assert not marker.exists()


def test_refuses_a_payload_hidden_in_torch_storage_bytes(tmp_path: Path) -> None:
    marker = tmp_path / "marker"
    inner = io.BytesIO()
    torch.save(_WritesMarker(marker), inner, _use_new_zipfile_serialization=False)
    outer = b"ctorch.storage\n_load_from_bytes\n(" + pickle.dumps(inner.getvalue(), protocol=3)[2:-1] + b"tR."
    with pytest.raises(DataError, match="evil.npy: .*torch storage refused.*Unsupported global"):
        load_pickled_npy(write_object_npy(tmp_path / "evil.npy", outer))
    assert not marker.exists()


class _RebuiltTensor:
    """Pickles as ``torch._utils._rebuild_tensor_v2`` of ``storage`` with the given backward hooks and metadata."""

    def __init__(self, storage, hooks: dict, *metadata: dict) -> None:
        self.storage, self.hooks, self.metadata = storage, hooks, metadata

    def __reduce__(self) -> tuple:
        return (torch._utils._rebuild_tensor_v2, (self.storage, 0, (2,), (1,), False, self.hooks, *self.metadata))


def _storage() -> torch.storage.TypedStorage:
    """A real storage, as a tensor pickles it (built directly: ``Tensor.storage()`` warns it is deprecated)."""
    return torch.storage.TypedStorage(wrap_storage=torch.arange(2.0).untyped_storage(), dtype=torch.float32,
                                      _internal=True)


@pytest.mark.parametrize("storage, hooks, metadata", [
    (_storage, {1: 2}, ()),  # backward hooks: callables, where an ordinary unpickler resolves them
    (_storage, {}, ({"x": 1},)),
    (lambda: [1.0, 2.0], {}, ()),  # not a storage at all
], ids=["hooks", "metadata", "non-storage"])
def test_refuses_a_tensor_rebuilt_with_hooks_metadata_or_no_storage(tmp_path: Path, storage, hooks, metadata) -> None:
    storage = storage()
    payload = pickle.dumps(np.array({"x": _RebuiltTensor(storage, hooks, *metadata)}, dtype=object), protocol=4)
    with pytest.raises(DataError, match="tensor rebuild with a non-storage, backward hooks or metadata is refused"):
        load_pickled_npy(write_object_npy(tmp_path / "odd.npy", payload))


def test_loads_nested_dicts_of_arrays_and_cpu_tensors(tmp_path: Path) -> None:
    features = {
        "apparel": {"cloth": {"test": {"cloth_2": torch.arange(6, dtype=torch.float16).reshape(2, 3)[:, 1:]}}},
        "numbers": {"a": np.arange(4.0), "names": [np.str_("x"), "y"], "set": {1, 2}},
    }
    path = tmp_path / "features.npy"
    np.save(path, np.array(features, dtype=object), allow_pickle=True)
    loaded = load_pickled_npy(path)
    tensor = loaded["apparel"]["cloth"]["test"]["cloth_2"]
    assert tensor.dtype == torch.float16 and torch.equal(tensor, features["apparel"]["cloth"]["test"]["cloth_2"])
    assert np.array_equal(loaded["numbers"]["a"], np.arange(4.0))
    assert loaded["numbers"]["names"] == ["x", "y"] and loaded["numbers"]["set"] == {1, 2}


def test_plain_and_multi_element_arrays(tmp_path: Path) -> None:
    np.save(tmp_path / "plain.npy", np.arange(6, dtype=np.int32).reshape(2, 3))
    assert np.array_equal(load_pickled_npy(tmp_path / "plain.npy"), np.arange(6).reshape(2, 3))
    np.save(tmp_path / "objects.npy", np.array(["a", None, 3], dtype=object), allow_pickle=True)
    assert load_pickled_npy(tmp_path / "objects.npy").tolist() == ["a", None, 3]


def test_not_an_npy_file(tmp_path: Path) -> None:
    (tmp_path / "x.npy").write_bytes(b"not numpy at all")
    with pytest.raises(DataError, match="x.npy: not a readable .npy file"):
        load_pickled_npy(tmp_path / "x.npy")


def test_payload_disagreeing_with_header(tmp_path: Path) -> None:
    path = write_object_npy(tmp_path / "odd.npy", pickle.dumps({"not": "an array"}, protocol=3))
    with pytest.raises(DataError, match="odd.npy: header says"):
        load_pickled_npy(path)


def test_real_object_npy_files_load(data_env: Path) -> None:
    raw = load_pickled_npy(data_env / "housekeep/amt_data/data.npy")
    assert sorted(raw) == ["objects", "ranks", "room_receptacles"]
    assert raw["ranks"].shape == (128, 269, 10)
