"""The best trial as an experiment config: ``python -m cg.run +experiment=best_<study>`` reruns the exported
one in ``conf/experiment``; the study folder's own copy is ``sweep_best_<study>``, another name, because Hydra
looks in ``conf/`` before any extra search path and would find the exported file of an earlier sweep."""
from __future__ import annotations

import os
from pathlib import Path

import yaml
from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import OmegaConf
from optuna.trial import FrozenTrial

from cg.sweep.compose import compose_full, override
from cg.sweep.spec import SweepSpec


def best_overrides(spec: SweepSpec, base: tuple[str, ...], trial: FrozenTrial) -> list[str]:
    """What the trial ran with, as a recipe: the fixed and command-line overrides, then its chosen values.

    The ``tracking`` group's overrides are left out: where runs are logged belongs to the command that reruns
    the recipe, and a database URI's password must not land in a config file that may be committed."""
    kept = [line for line, item in zip(base, OverridesParser.create().parse_overrides(list(base)))
            if item.key_or_group.split(".")[0] != "tracking"]
    return [*kept, *(override(p.key, trial.params[p.key]) for p in spec.params)]


def experiment_config(overrides: list[str]) -> dict:
    """A ``_global_`` config equal to ``overrides``: group choices in its defaults list, values as keys."""
    groups = set(compose_full(overrides).hydra.runtime.choices)
    defaults, values = [], OmegaConf.create()
    for item in OverridesParser.create().parse_overrides(overrides):
        value = item.value()
        if item.key_or_group in groups:
            prefix = "" if item.is_add() else "override "
            defaults.append({f"{prefix}/{item.key_or_group}": value})
        else:
            OmegaConf.update(values, item.key_or_group, value, force_add=True)
    body = OmegaConf.to_container(values)
    return {"defaults": defaults, **body} if defaults else body


def experiment_name(study: str, search_path: Path | None = None) -> str:
    """``best_<study>`` in ``conf/experiment``, ``sweep_best_<study>`` in a study's own config folder."""
    return f"sweep_best_{study}" if search_path else f"best_{study}"


def rerun_command(study: str, search_path: Path | None = None) -> str:
    """How to rerun the best trial: from ``conf/experiment/``, or from the extra config folder
    ``search_path`` holding ``experiment/sweep_best_<study>.yaml``."""
    extra = f"'hydra.searchpath=[file://{search_path}]' " if search_path else ""
    return f"python -m cg.run {extra}+experiment={experiment_name(study, search_path)}"


def write_best(directory: Path, study: str, spec: SweepSpec, base: tuple[str, ...], trial: FrozenTrial,
               search_path: Path | None = None) -> Path:
    """Write ``<directory>/<experiment_name>.yaml`` (atomically: several workers may finish together);
    ``search_path`` is the config folder it is found from, when that is not ``conf/``."""
    overrides = best_overrides(spec, base, trial)
    header = (f"# @package _global_\n"
              f"# Best trial {trial.number} of sweep {study} ({spec.objective} {trial.value:.4f}) from {spec.path}.\n"
              f"# Rerun: {rerun_command(study, search_path)}\n"
              f"# Overrides: {' '.join(overrides)}\n")
    path = Path(directory) / f"{experiment_name(study, search_path)}.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    scratch = path.with_name(f".{path.name}.{os.getpid()}")
    scratch.write_text(header + yaml.safe_dump(experiment_config(overrides), sort_keys=False))
    scratch.replace(path)
    return path
