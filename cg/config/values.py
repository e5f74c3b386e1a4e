"""The checks the config schemas run on their values, and the command line's output folders before Hydra makes
them: each raises ``ConfigError("key=value: expected ...")``."""
from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Dict

from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException

from cg.errors import ConfigError
from cg.outputs import OUTPUT_ENV

FOLDER_KEYS = ("paths.output_dir", "hydra.run.dir", "hydra.sweep.dir")  # what Hydra makes before a task runs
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


def check_output_folders(arguments: Sequence[str]) -> None:
    """A ``ConfigError`` naming the first output folder that cannot be made: ``$CG_OUTPUT_DIR`` when set, then
    each override of :data:`FOLDER_KEYS` in ``arguments`` (a command line) that is a plain path. Hydra makes
    its job folder before any check of ours, so a bad one ended in its traceback."""
    if os.environ.get(OUTPUT_ENV):
        makeable(OUTPUT_ENV, os.environ[OUTPUT_ENV])
    for argument in arguments:
        key = argument.partition("=")[0]
        if key not in FOLDER_KEYS:
            continue
        try:
            value = OverridesParser.create().parse_override(argument).value()  # unquoted as Hydra reads it
        except HydraException:
            continue  # Hydra says what is wrong with it
        if isinstance(value, str) and "${" not in value:  # a sweep of several, or a path made of others: later
            makeable(key, value)
