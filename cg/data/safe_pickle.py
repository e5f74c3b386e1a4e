"""Load ``.npy`` files without ``allow_pickle=True``.

The object-array ``.npy`` files of this project are ``np.save`` of a dict
wrapped in a 0-d object array, i.e. a pickle. ``np.load(allow_pickle=True)``
would run any callable the pickle names, so the payload is instead read by
:class:`RestrictedUnpickler`, which resolves only the globals needed to rebuild
numpy arrays, plain containers and CPU torch tensors, and refuses the rest.
"""
from __future__ import annotations

import io
import pickle
from collections import OrderedDict
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any, BinaryIO

import numpy as np
import torch
from numpy.lib import format as npy_format

from cg.data.errors import DataError
from cg.errors import first_line

try:
    from numpy._core import multiarray as _multiarray
except ImportError:  # numpy < 2 has no numpy._core
    from numpy.core import multiarray as _multiarray


def _storage_from_bytes(data: bytes) -> torch.storage.TypedStorage:
    """Safe stand-in for ``torch.storage._load_from_bytes``, which calls ``torch.load(weights_only=False)``."""
    try:
        storage = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as error:
        raise pickle.UnpicklingError(f"torch storage refused by torch.load(weights_only=True): {refusal(error)}") from None
    if not isinstance(storage, torch.storage.TypedStorage):
        raise pickle.UnpicklingError(f"torch storage bytes held a {type(storage).__name__}, expected a storage")
    return storage


def refusal(error: pickle.UnpicklingError) -> str:
    """What ``torch.load(weights_only=True)`` refused, in a few words: torch's message wraps it in advice
    that ends by suggesting ``weights_only=False``, which would run whatever the file names."""
    boilerplate = ("Weights only load failed", "Re-running", "Please file an issue", "Check the documentation",
                   "In PyTorch")
    lines = [line.strip().removeprefix("WeightsUnpickler error:").strip() for line in str(error).splitlines()]
    detail = [line for line in lines if line and not line.startswith(boilerplate)]
    return "; ".join(detail) or "not a weights-only file"


def load_tensors(path: str | Path) -> Any:
    """``torch.load(path, weights_only=True)`` on the CPU: tensors and plain containers, nothing that runs.

    Raises DataError naming the file: for a file that needs more than that, what was refused."""
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as error:
        raise DataError(f"{path}: refused to load ({refusal(error)}): only tensors and plain containers are "
                        "read from a file, since anything else would run code it names") from None
    except OSError as error:
        raise DataError(f"{path}: cannot read it ({error.strerror or type(error).__name__})") from None
    except KeyError:  # torch's legacy format looked up the file's first bytes as its magic number
        raise DataError(f"{path}: not a torch file (an unknown format)") from None
    except (RuntimeError, EOFError, ValueError) as error:
        raise DataError(f"{path}: not a torch file ({first_line(error)})") from None


def _rebuild_tensor(
    storage: Any, offset: int, size: tuple, stride: tuple, requires_grad: bool, hooks: Any, metadata: Any = None
) -> torch.Tensor:
    """``torch._utils._rebuild_tensor_v2`` restricted to real storages and no backward hooks (hooks are callables)."""
    if not isinstance(storage, torch.storage.TypedStorage) or hooks or metadata:
        raise pickle.UnpicklingError("tensor rebuild with a non-storage, backward hooks or metadata is refused")
    return torch._utils._rebuild_tensor_v2(storage, offset, size, stride, requires_grad, OrderedDict())


_NUMPY_MODULES = ("numpy.core.multiarray", "numpy._core.multiarray")
_NUMPY_FUNCTIONS = {"_reconstruct": _multiarray._reconstruct, "scalar": _multiarray.scalar}
ALLOWED_GLOBALS: Mapping[tuple[str, str], Any] = MappingProxyType({
    ("numpy", "ndarray"): np.ndarray,
    ("numpy", "dtype"): np.dtype,
    # numpy >= 2 pickles name numpy._core, older ones numpy.core.
    **{(module, name): obj for module in _NUMPY_MODULES for name, obj in _NUMPY_FUNCTIONS.items()},
    **{("builtins", t.__name__): t for t in (dict, list, set, frozenset, tuple)},
    ("collections", "OrderedDict"): OrderedDict,
    ("torch._utils", "_rebuild_tensor_v2"): _rebuild_tensor,
    ("torch.storage", "_load_from_bytes"): _storage_from_bytes,
})


class RestrictedUnpickler(pickle.Unpickler):
    """An unpickler that resolves only :data:`ALLOWED_GLOBALS` (and has no persistent ids)."""

    def find_class(self, module: str, name: str) -> Any:
        try:
            return ALLOWED_GLOBALS[(module, name)]
        except KeyError:
            raise pickle.UnpicklingError(f"refused global {module}.{name}") from None


def load_pickled_npy(path: str | Path) -> Any:
    """Load any ``.npy`` without ``allow_pickle=True``.

    Object arrays are unpickled by :class:`RestrictedUnpickler`; a 0-d object
    array (how ``np.save`` stores a dict) is unwrapped to the object itself, any
    other object array is returned as an array. Plain arrays come from
    ``np.load(allow_pickle=False)``. Raises DataError naming the file and, for a
    refused pickle, the refused global.
    """
    path = Path(path)
    with open(path, "rb") as handle:
        shape, dtype = _read_header(handle, path)
        try:
            if not dtype.hasobject:
                return np.load(path, allow_pickle=False)
            array = RestrictedUnpickler(handle, encoding="latin1").load()
        # Malformed bytes can make any allowed constructor raise anything; all mean "bad file".
        except Exception as error:
            raise DataError(f"{path}: cannot load the array safely: {error}") from error
    if not isinstance(array, np.ndarray) or array.shape != shape or array.dtype != dtype:
        found = f"{type(array).__name__} {getattr(array, 'shape', '')} {getattr(array, 'dtype', '')}"
        raise DataError(f"{path}: header says an array of shape {shape} dtype {dtype}, the payload is {found}")
    return array.item() if array.shape == () else array


def _read_header(handle: BinaryIO, path: Path) -> tuple[tuple[int, ...], np.dtype]:
    try:
        version = npy_format.read_magic(handle)
        if version == (1, 0):
            shape, _fortran, dtype = npy_format.read_array_header_1_0(handle)
        elif version == (2, 0):
            shape, _fortran, dtype = npy_format.read_array_header_2_0(handle)
        else:
            raise ValueError(f"unsupported .npy format version {version}, expected 1.0 or 2.0")
    except ValueError as error:
        raise DataError(f"{path}: not a readable .npy file: {error}") from error
    return shape, dtype
