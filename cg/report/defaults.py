"""What the config says about the paper setting: default choices, each group's options, the ablation grids.

Read from ``conf/`` so the report never types a default value or an option list itself; the results
themselves still come from MLflow alone.
"""
from __future__ import annotations

from pathlib import Path

import yaml
from hydra import compose, initialize_config_dir

import cg.config  # noqa: F401  (registers the schemas that conf/ extends)

CONF = Path(__file__).resolve().parents[2] / "conf"
GROUPS = ("method", "arch", "features", "protocol", "inference", "edges", "model", "loss", "sampling")
NUMBERS = ("loss.temperature", "sampling.k")


def paper_defaults(conf: Path = CONF) -> dict[str, object]:
    """``{"method": "clipgraphs", ..., "loss.temperature": <float>, "sampling.k": <int>}`` of the default config."""
    with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
        cfg = compose("config", return_hydra_config=True)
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
    """``{swept key: (ablation name, values)}`` from the comma lists in ``conf/ablation/*.yaml``."""
    grids = {}
    for path in sorted((conf / "ablation").glob("*.yaml")):
        params = ((yaml.safe_load(path.read_text()) or {}).get("hydra") or {}).get("sweeper", {}).get("params") or {}
        for key, spec in params.items():
            text = str(spec)
            if "(" not in text:  # range(...), choice(...) and interval(...) sweeps are Optuna's, not a grid
                grids[key.lstrip("+~")] = (path.stem, [v.strip() for v in text.split(",")])
    return grids
