"""What the config says about the paper setting: default choices, each group's options, the ablation grids.

Read from ``conf/`` so the report never types a default value or an option list itself; the results
themselves still come from MLflow alone.
"""
from __future__ import annotations

from pathlib import Path

import yaml
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.initialize import get_gh_backup, restore_gh_from_backup

import cg.config  # noqa: F401  (registers the schemas that conf/ extends)

CONF = Path(__file__).resolve().parents[2] / "conf"
GROUPS = ("method", "arch", "features", "protocol", "selection", "labels", "inference", "edges", "model", "loss",
          "sampling")
NUMBERS = ("loss.temperature", "sampling.k")


def paper_defaults(conf: Path = CONF) -> dict[str, object]:
    """``{"method": "clipgraphs", ..., "loss.temperature": <float>, "sampling.k": <int>}`` of the default config."""
    backup = get_gh_backup()  # a caller's Hydra (a test, an app) is put back as it was
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
            cfg = compose("config", return_hydra_config=True)
    finally:
        restore_gh_from_backup(backup)
    choices = cfg.hydra.runtime.choices
    values = {group: choices[group] for group in GROUPS}
    for key in NUMBERS:
        group, name = key.split(".")
        values[key] = cfg[group][name]
    return values


def options(group: str, conf: Path = CONF) -> list[str]:
    """The options of a config group (its YAML files), sorted."""
    return sorted(path.stem for path in (conf / group).glob("*.yaml"))


def ablation_grids(conf: Path = CONF) -> dict[str, tuple[str, list[str]]]:
    """``{swept key: (ablation name, values)}`` from the one-axis comma lists in ``conf/ablation/*.yaml``.

    Grids over several axes (a full factorial) are left out: they do not vary one axis at a time.
    """
    grids = {}
    for path in sorted((conf / "ablation").glob("*.yaml")):
        params = sweeper_params(path)
        if len(params) != 1:
            continue
        (key, spec), = params.items()
        if "(" not in str(spec):  # range(...), choice(...) and interval(...) are not plain lists
            grids[key.lstrip("+~")] = (path.stem, [v.strip() for v in str(spec).split(",")])
    return grids


def grid_axes(name: str, conf: Path = CONF) -> list[str]:
    """The keys that ``conf/ablation/<name>.yaml`` sweeps, in its order (empty if there is no such preset)."""
    path = conf / "ablation" / f"{name}.yaml"
    return [key.lstrip("+~") for key in sweeper_params(path)] if path.exists() else []


def sweeper_params(path: Path) -> dict:
    """The ``hydra.sweeper.params`` mapping of a preset file (empty when it sets none)."""
    return ((yaml.safe_load(path.read_text()) or {}).get("hydra") or {}).get("sweeper", {}).get("params") or {}
