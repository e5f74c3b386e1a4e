"""What the config says about the paper setting: default choices, each group's options, the ablation grids.

Read from ``conf/`` so the report never types a default value or an option list itself; the results
themselves still come from MLflow alone.
"""
from __future__ import annotations

from pathlib import Path

import yaml

from cg.config import CONF, compose

GROUPS = ("method", "arch", "features", "protocol", "selection", "labels", "inference", "edges", "model", "loss",
          "sampling")
NUMBERS = ("loss.temperature", "sampling.k")


def paper_defaults(conf: Path = CONF) -> dict[str, object]:
    """``{"method": "clipgraphs", ..., "loss.temperature": <float>, "sampling.k": <int>}`` of the default config."""
    cfg = compose([], with_hydra=True, conf=conf)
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
