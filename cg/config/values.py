"""The checks the config schemas run on their values: each raises ``ConfigError("key=value: expected ...")``."""
from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Dict

from cg.errors import ConfigError

Target = Dict[str, Any]  # a node with a ``_target_``: the class or function an option builds


def expect(ok: bool, key: str, value: object, expected: str) -> None:
    """Raise ``ConfigError("key=value: expected ...")`` unless ``ok``."""
    if not ok:
        raise ConfigError(f"{key}={value!r}: expected {expected}")


def positive(key: str, value: float) -> None:
    expect(math.isfinite(value) and value > 0, key, value, "a finite value > 0")


def one_of(key: str, value: object, options: tuple) -> None:
    expect(value in options, key, value, f"one of {', '.join('null' if o is None else str(o) for o in options)}")


def makeable(key: str, value: str) -> None:
    """``value`` is a folder, or one that can be made: its nearest existing ancestor is a folder we may write in."""
    path = Path(value).absolute()
    found = next(p for p in (path, *path.parents) if p.exists())
    why = "a file" if not found.is_dir() else None if found == path or os.access(found, os.W_OK) else "not writable"
    expect(why is None, key, value, f"a folder, or one that can be made ({found} is {why})")


def has_target(key: str, node: Target) -> None:
    expect(isinstance(node.get("_target_"), str), key, node, "a mapping with a _target_")
