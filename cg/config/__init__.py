"""The project's configs: composing ``conf/`` as ``@hydra.main`` does, and what a config may name.

Checking a composed config before anything runs is ``cg.config.validation`` (it builds classes, so it needs
torch; the report, which only composes, does not import it).
"""
from __future__ import annotations

from pathlib import Path

import yaml
from hydra import compose as hydra_compose
from hydra import initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.initialize import get_gh_backup, restore_gh_from_backup
from omegaconf import DictConfig, OmegaConf

from cg.errors import ConfigError

__all__ = ["CONF", "ConfigError", "check_targets", "compose", "default_choices", "project_targets"]

CONF = Path(__file__).resolve().parents[2] / "conf"


def compose(overrides: list[str], with_hydra: bool = False, conf: Path = CONF) -> DictConfig:
    """``conf/config.yaml`` with ``overrides``, as ``@hydra.main`` composes it (with the ``hydra`` node if
    asked). Commands that are not Hydra apps compose through here; a caller's Hydra state (a test, an app)
    is put back as it was."""
    backup = get_gh_backup()
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
            return hydra_compose("config", overrides=list(overrides), return_hydra_config=with_hydra)
    finally:
        restore_gh_from_backup(backup)


def default_choices(conf: Path = CONF) -> dict[str, str]:
    """The option each config group takes when the command line names none (``conf/config.yaml``'s defaults)."""
    defaults = yaml.safe_load((conf / "config.yaml").read_text()).get("defaults", [])
    return {group: option for entry in defaults if isinstance(entry, dict) for group, option in entry.items()}


def project_targets(conf: Path = CONF) -> frozenset[str]:
    """Every ``_target_`` an option file of ``conf/`` names: what a config rebuilt from a run's record may call."""
    found: set[str] = set()

    def walk(node: object) -> None:
        if isinstance(node, dict):
            found.update(v for k, v in node.items() if k == "_target_" and isinstance(v, str))
            for value in node.values():
                walk(value)
        elif isinstance(node, list):
            for value in node:
                walk(value)

    for path in conf.rglob("*.yaml"):
        walk(yaml.safe_load(path.read_text()))
    return frozenset(found)


def check_targets(cfg: DictConfig, source: str, allowed: frozenset[str]) -> None:
    """Refuse a config that names a ``_target_`` outside ``allowed`` (before anything is built from it)."""
    plain = OmegaConf.to_container(OmegaConf.masked_copy(cfg, [k for k in cfg if k != "hydra"]), resolve=False)
    stack = [plain]
    while stack:
        node = stack.pop()
        if isinstance(node, dict):
            target = node.get("_target_")
            if target is not None and target not in allowed:
                raise ConfigError(f"{source}: refused _target_={target!r}: not one of the project's own config options")
            stack.extend(node.values())
        elif isinstance(node, list):
            stack.extend(node)
