"""The checks of ``cg.config.validation.validate`` that build classes (after the schema's, before any MLflow run
exists): across config groups for the unseen-category methods, and the split and network built once. Each
raises ConfigError naming the key, the value and what was expected."""
from __future__ import annotations

import re

import torch
from hydra.errors import InstantiationException
from hydra.utils import get_class, instantiate
from omegaconf import DictConfig, OmegaConf

from cg.errors import ConfigError, first_line
from cg.model.adapters import check_settings
from cg.tracking.params import read_groups
from cg.train.selection import candidates

ADAPTER_METHODS = "method=prototypes|wise|cache"
_ARGUMENTS = re.compile(r"unexpected keyword argument|missing \d+ required")  # Python's binding errors of a call


def check_builds(cfg: DictConfig) -> None:
    """The methods' settings, then the split and ``model.net`` built as their classes check their fields, where
    the method reads them (``method.groups``: a baseline builds neither, an adapter no network)."""
    check_methods(cfg)
    reads = read_groups(cfg)
    if "protocol" in reads:  # the split needs the features to run, not to be built
        _build(cfg.protocol.split, "protocol.split")
    # meta: no memory, no initialisation, ~5 ms, but ~0.5 s of imports (sympy), which a training run pays anyway
    if "model" in reads and OmegaConf.select(cfg, "model.net") is not None:
        check_network(cfg)
        _build(cfg.model.net, "model.net", "meta")


def check_methods(cfg: DictConfig) -> None:
    """``method.search`` is a grid of numbers and ``method.adapter`` takes sensible steps; soft labels and
    averaged ensembles need an adapter method."""
    adapter = "adapter" in cfg.method
    if adapter:
        grid = candidates(OmegaConf.to_container(cfg.method.search, resolve=True))
        check_settings(get_class(cfg.method.adapter._target_), {key: [c[key] for c in grid] for key in grid[0]})
        _numbers(cfg.method.adapter, "method.adapter", {"steps": (int, 0), "lr": (float, None)})
    combine = OmegaConf.select(cfg, "arch.combine", default="concat")  # the schema checked its value
    if cfg.method.name != "clipgraphs" or adapter:
        return
    if combine == "mean":
        raise ConfigError(f"arch={cfg.arch.name} averages per-backbone fits, which {ADAPTER_METHODS} do; "
                         "a graph trains on one feature (arch=ensemble_concat)")
    if "labels" in cfg and not instantiate(cfg.labels).hard:
        raise ConfigError("labels=housekeep_soft and labels=mixed give soft room scores, which " + ADAPTER_METHODS +
                         " fit; a graph needs one room per object (labels=housekeep_top or released)")


def check_network(cfg: DictConfig, n_rooms: int | None = None) -> None:
    """``model.net`` fits its inputs: the features' width ``arch.dim`` and, once the data says how many rooms
    there are (``n_rooms``), a network with a node per room has that many."""
    net, dim = cfg.model.net, OmegaConf.select(cfg, "arch.dim")
    if "in_dim" in net and dim is not None and net.in_dim != dim:
        raise ConfigError(f"model.net.in_dim={net.in_dim}: expected arch.dim={dim}, the features' width")
    if n_rooms is not None and "n_rooms" in net and net.n_rooms != n_rooms:
        raise ConfigError(f"model.net.n_rooms={net.n_rooms}: expected the data's {n_rooms} rooms")


def _numbers(node, where: str, kinds: dict[str, tuple[type, int | None]]) -> None:
    """Each present key is a number of its kind, >= the given minimum (None: > 0)."""
    for key, (kind, minimum) in kinds.items():
        if key not in node:
            continue
        value = node[key]
        number = isinstance(value, (int, float)) and not isinstance(value, bool) and (kind is float or isinstance(value, int))
        if not number or (value <= 0 if minimum is None else value < minimum):
            expected = "> 0" if minimum is None else f">= {minimum}"
            raise ConfigError(f"{where}.{key}={value!r}: expected {'an integer' if kind is int else 'a number'} {expected}")


def _build(node: DictConfig, key: str, device: str = "cpu") -> None:
    """Build ``node`` on ``device`` for its class's own checks of its fields: the ``ValueError`` of a
    constructor that refuses a value, or Python's refusal of a key it does not take, becomes the
    ``ConfigError`` naming ``key``; any other error is a bug."""
    try:
        with torch.device(device):
            instantiate(node)
    except InstantiationException as error:
        cause = error.__cause__
        if isinstance(cause, ConfigError):
            raise cause from None
        if isinstance(cause, ValueError) or isinstance(cause, TypeError) and _ARGUMENTS.search(str(cause)):
            message = first_line(cause)
            raise ConfigError(message if message.startswith(key) else f"{key}: {message}") from None
        raise
