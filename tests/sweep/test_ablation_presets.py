"""The ablation presets compose into the intended grids (a parallel multirun of one: tests/test_entry_points.py)."""
from __future__ import annotations

import math

import pytest
from hydra.core.override_parser.overrides_parser import OverridesParser

from tests.conftest import CONF, compose_config

JOBS = {"loss": 5, "edges": 6, "sampling": 3, "model": 6, "k": 6, "temperature": 7, "full": 540}


def grid(params) -> list[list[str]]:
    """Each axis of a ``hydra.sweeper.params`` mapping as its list of overrides, as the basic sweeper expands it."""
    parsed = OverridesParser.create().parse_overrides([f"{key}={value}" for key, value in params.items()])
    return [[f"{o.key_or_group}={v}" for v in o.sweep_string_iterator()] for o in parsed]


def test_every_preset_is_tested():
    assert {p.stem for p in (CONF / "ablation").glob("*.yaml")} == set(JOBS)


@pytest.mark.parametrize("preset", sorted(JOBS))
def test_a_preset_composes_into_its_grid(preset, tmp_path):
    axes = grid(compose_config([f"+ablation={preset}"], tmp_path).hydra.sweeper.params)
    assert math.prod(len(axis) for axis in axes) == JOBS[preset]
    for pick in (0, -1):  # the first and the last job of the grid compose too
        compose_config([f"+ablation={preset}", *(axis[pick] for axis in axes)], tmp_path)


def test_the_full_grid_renders_no_per_job_figure_and_a_small_grid_does(tmp_path):
    full = compose_config(["+ablation=full"], tmp_path)
    assert (full.train.tsne, full.tracking.figures) == (False, False)  # 540 of each would cost minutes
    assert compose_config(["+ablation=loss"], tmp_path).tracking.figures
