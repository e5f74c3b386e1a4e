"""Hydra's compose API standing in for ``@hydra.main``: a trial's config, with HydraConfig set so
``cg.run.run`` works as in a CLI run, and the up-front checks of a search space against ``conf/``."""
from __future__ import annotations

import copy
from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from hydra.errors import HydraException
from omegaconf import DictConfig, OmegaConf, open_dict, read_write

from cg.config import compose
from cg.config.validation import validate
from cg.errors import one_line
from cg.sweep.spec import ParamSpec, SweepSpec, SweepSpecError


def override(key: str, value: object) -> str:
    """``key=value`` as Hydra parses it back to the same value."""
    if isinstance(value, bool):
        return f"{key}={str(value).lower()}"
    return f"{key}={'null' if value is None else value}"


def compose_full(overrides: list[str]) -> DictConfig:
    """The project's config with ``overrides``, the ``hydra`` node included."""
    return compose(overrides, with_hydra=True)


def task_config(full: DictConfig) -> DictConfig:
    """``full`` without its ``hydra`` node, as ``@hydra.main`` passes a config to the task."""
    task = copy.deepcopy(full)
    with read_write(task), open_dict(task):
        del task["hydra"]
    return task


def prepare_job(full: DictConfig, output_dir: Path, job_num: int) -> DictConfig:
    """Set HydraConfig from ``full`` as a job would see it, write ``.hydra/`` like Hydra does, and
    return the task config (the ``hydra`` node removed, as ``@hydra.main`` passes it)."""
    with open_dict(full):
        full.hydra.runtime.output_dir = str(output_dir)
        full.hydra.job.num = job_num
    HydraConfig.instance().set_config(full)
    task = task_config(full)
    hydra_dir = output_dir / full.hydra.output_subdir
    hydra_dir.mkdir(parents=True, exist_ok=True)
    OmegaConf.save(task, hydra_dir / "config.yaml")
    OmegaConf.save(full.hydra, hydra_dir / "hydra.yaml")
    OmegaConf.save(OmegaConf.create(list(full.hydra.overrides.task)), hydra_dir / "overrides.yaml")
    return task


def check_space(spec: SweepSpec, base: list[str]) -> DictConfig:
    """Compose the fixed overrides, then each parameter at each bound (or choice), so an unknown key,
    a wrong type or an out-of-range value fails now, naming the field, rather than at trial N.

    Returns the composed base config (``hydra`` node included)."""
    full = _compose_checked(spec, "overrides", base)
    choices = full.hydra.runtime.choices
    for param in spec.params:
        if param.key not in choices and OmegaConf.select(full, param.key, default=_MISSING) is _MISSING:
            raise SweepSpecError(f"{spec.path}: params.{param.key}: no such config key or config group "
                                 f"(got {param.key!r})")
        for value in param.extremes():
            _compose_checked(spec, f"params.{param.key}", [*base, override(param.key, value)], param)
    return full


_MISSING = object()


def _compose_checked(spec: SweepSpec, where: str, overrides: list[str], param: ParamSpec | None = None) -> DictConfig:
    try:
        full = compose_full(overrides)
        task = task_config(full)
        validate(task)
        OmegaConf.to_container(task, resolve=True)
    except (HydraException, ValueError, TypeError) as error:
        value = overrides[-1] if param is not None else list(spec.overrides)
        raise SweepSpecError(f"{spec.path}: {where}: {one_line(error)} (got {value!r})") from error
    return full
