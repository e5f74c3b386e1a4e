"""The project's multirun sweeper (``hydra/sweeper=grid``, the default in ``conf/config.yaml``).

Hydra finds sweepers only in the ``hydra_plugins`` namespace package, hence this folder at the root.
"""
from __future__ import annotations

from collections.abc import Sequence

from hydra._internal.core_plugins.basic_sweeper import BasicSweeper


class GridSweeper(BasicSweeper):
    """Hydra's basic sweeper (the same jobs, overrides and order) with a cheaper check before launching.

    The basic sweeper composes every job's config before the first job starts, only to see that it
    composes; each job composes it again where it runs. At ~0.15 s a composition, the 540 jobs of
    ``+ablation=full`` spent ~80 s of a 2-worker grid in that check, with the workers idle. This one
    composes the first job, then that job with each other value of each swept key in place (17 configs
    for the full grid): an unknown option, key or malformed value of any axis still fails before any
    job runs. A failure that only a combination of values causes fails that job's own composition.
    """

    def validate_batch_is_legal(self, batch: Sequence[Sequence[str]]) -> None:
        if not batch:
            return
        first = list(batch[0])
        seen = {(i, item) for i, item in enumerate(first)}
        self.hydra_context.config_loader.load_sweep_config(self.config, first)
        for overrides in batch[1:]:
            for i, item in enumerate(overrides):
                if (i, item) not in seen:
                    seen.add((i, item))
                    self.hydra_context.config_loader.load_sweep_config(self.config, [*first[:i], item, *first[i + 1:]])
