"""The project's multirun sweeper (``hydra/sweeper=grid``, the default in ``conf/config.yaml``).

Hydra finds sweepers only in the ``hydra_plugins`` namespace package, hence this folder at the root.
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import OmegaConf


class GridSweeper(BasicSweeper):
    """Hydra's basic sweeper (the same jobs, overrides and order) that checks every job before launching any.

    The basic sweeper composes each batch's configs before launching it, only to see that they compose;
    each job composes its config again where it runs. At ~0.15 s a composition, the 540 jobs of
    ``+ablation=full`` spent ~80 s of a 2-worker grid in that check, with the workers idle. This one
    composes the first job, then that job with each other value of each swept key in place (17 configs
    for the full grid), and checks each as ``cg.config.validation.validate`` does, the schema of all of them
    first, then the classes they build: an unknown option or key, a malformed value or one out of its range
    of any axis refuses the whole command before any job runs (a schema error before torch is imported),
    and before the multirun's MLflow parent run is opened (callbacks' ``on_jobs_checked``, after the check).
    A failure that only a combination of values causes fails that job alone.
    """

    def sweep(self, arguments: list[str]) -> Any:
        self.check_settings()
        self.check_jobs(self._jobs(arguments))
        for callback in self.hydra_context.callbacks.callbacks:  # the MLflow parent run's
            if hasattr(callback, "on_jobs_checked"):
                callback.on_jobs_checked(config=self.config)
        return super().sweep(arguments)

    def validate_batch_is_legal(self, batch: Sequence[Sequence[str]]) -> None:
        """Nothing left to check: ``sweep`` checked every batch before launching the first."""

    def check_settings(self) -> None:
        """This sweeper's batch size and the launcher's worker count, which the plugins check only once the
        parent run exists (joblib's ValueError, submitit's bare assertion)."""
        from cg.errors import ConfigError

        batch = self.max_batch_size
        if batch is not None and not (isinstance(batch, int) and batch >= 1):
            raise ConfigError(f"hydra.sweeper.max_batch_size={batch!r}: expected null or an integer >= 1")
        workers = OmegaConf.select(self.config, "hydra.launcher.n_jobs") if self.config is not None else None
        if workers is not None and not (isinstance(workers, int) and workers != 0):
            raise ConfigError(f"hydra.launcher.n_jobs={workers!r}: expected an integer >= 1 (joblib's -N: all cores but N-1)")

    def check_jobs(self, jobs: Sequence[Sequence[str]]) -> None:
        """Compose the first job, then it with each value no earlier job had, in its place; check every one
        against the schema, then build their classes: a value the schema refuses answers before torch loads."""
        # heavy: Hydra imports every plugin module in every process
        from cg.config.validation import check_builds, check_schema
        from cg.errors import ConfigError, one_line

        configs = [(overrides, self.hydra_context.config_loader.load_sweep_config(self.config, overrides))
                   for overrides in _variants(jobs)]
        for check in (check_schema, check_builds):
            for overrides, cfg in configs:
                try:
                    check(cfg)
                except ConfigError as error:
                    raise ConfigError(f"{one_line(error)} (in the multirun job {' '.join(overrides)})") from None

    def _jobs(self, arguments: list[str]) -> list[list[str]]:
        """Every job's overrides, in launch order, as the basic sweeper makes them."""
        parser = OverridesParser.create(config_loader=self.hydra_context.config_loader)
        (jobs,) = self.split_arguments(parser.parse_overrides([*self._parse_config(), *arguments]), None)
        return jobs


def _variants(jobs: Sequence[Sequence[str]]) -> list[list[str]]:
    """The first job, then for each (position, value) no earlier job had, the first job with it in place."""
    if not jobs:
        return []
    first = list(jobs[0])
    seen = set(enumerate(first))
    variants = [first]
    for overrides in jobs[1:]:
        for i, item in enumerate(overrides):
            if (i, item) not in seen:
                seen.add((i, item))
                variants.append([*first[:i], item, *first[i + 1:]])
    return variants

