"""Checks across config groups for the unseen-category methods, run by ``cg.config.validate`` before any
MLflow run exists: each raises ConfigError naming the key, the value and what was expected."""
from __future__ import annotations

from hydra.utils import get_class, instantiate
from omegaconf import DictConfig, OmegaConf

from cg.errors import ConfigError
from cg.model.adapters import check_settings
from cg.train.selection import candidates

ADAPTER_METHODS = "method=prototypes|wise|cache"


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
