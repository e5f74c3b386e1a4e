"""Checking a composed config before anything runs: every group against its schema (``cg.config.schemas``),
every number finite, every path that must exist existing, and the classes that need no data built once.

Checks that need the data (K against the negatives a graph has, folds against its objects, the feature
width against ``arch.dim``) run where the data is loaded, still before a run is created.
"""
from __future__ import annotations

import functools
import math
import typing

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from cg.config.schemas import Config
from cg.errors import ConfigError, first_line


def validate(cfg: DictConfig) -> Config:
    """The typed, range-checked config; raises ``ConfigError`` naming the first bad key and value."""
    checked = check_schema(cfg)
    check_builds(cfg)
    return checked


def check_schema(cfg: DictConfig) -> Config:
    """``validate``'s checks that need no torch: the config against ``Config``, its numbers and its paths."""
    task = OmegaConf.masked_copy(cfg, [key for key in cfg if key != "hydra"])
    try:
        plain = OmegaConf.to_container(task, resolve=True, throw_on_missing=True)
    except OmegaConfBaseException as error:
        raise ConfigError(f"{_key(error)}: {first_line(error)}") from None
    _check_finite(plain, "")
    try:
        merged = OmegaConf.merge(_schema(), plain)
    except OmegaConfBaseException as error:
        raise ConfigError(_describe(error, plain)) from None
    checked = OmegaConf.to_object(merged)
    checked.check()
    return checked


@functools.cache
def _schema() -> DictConfig:
    """``Config`` as an OmegaConf node, built once per process: ~12 ms, a third of a grid job's check.
    ``OmegaConf.merge`` works on a copy of its first argument, so no check changes what the next one sees."""
    return OmegaConf.structured(Config)


def check_builds(cfg: DictConfig) -> None:
    """``validate``'s checks that build classes (``cg.train.checks``), for a config the schema accepted."""
    # building classes needs torch (~2 s to import): imported only once the schema has accepted the values
    from cg.train.checks import check_builds as build  # noqa: PLC0415

    build(cfg)


def _check_finite(node: object, key: str) -> None:
    """NaN or infinity anywhere is a mistake (``train.lr=inf`` trains nothing, ``nan`` compares false)."""
    if isinstance(node, dict):
        for name, value in node.items():
            _check_finite(value, f"{key}.{name}" if key else str(name))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            _check_finite(value, f"{key}[{i}]")
    elif isinstance(node, float) and not math.isfinite(node):
        raise ConfigError(f"{key}={node}: expected a finite number")


def _describe(error: OmegaConfBaseException, plain: dict) -> str:
    """``key=value: expected <type>`` for a value of the wrong type, ``key: not a known key`` for a typo."""
    key = _key(error)
    expected = _expected_type(key)
    if expected is None:
        return f"{key}: not a key of this config group ({first_line(error)})"
    return f"{key}={_lookup(plain, key)!r}: expected {expected}"


def _key(error: OmegaConfBaseException) -> str:
    return str(getattr(error, "full_key", "") or getattr(error, "key", "") or "config")


def _expected_type(key: str) -> str | None:
    """The annotated type of ``key`` in ``Config`` in words, or None where the schema has no such key."""
    schema: object = Config
    for part in key.split("."):
        hints = typing.get_type_hints(schema) if isinstance(schema, type) else {}
        if part not in hints:
            return None
        schema = hints[part]
    names = {int: "an integer", float: "a number", str: "a string", bool: "true or false"}
    args = [a for a in typing.get_args(schema) if a is not type(None)]
    if args and len(args) == 1 and args[0] in names:
        return f"{names[args[0]]} or null"
    return names.get(schema, str(schema).replace("typing.", ""))


def _lookup(plain: dict, key: str) -> object:
    node: object = plain
    for part in key.split("."):
        node = node.get(part) if isinstance(node, dict) else None
    return node
