"""Per-object AP read back from runs' artifacts, and over seeds: the same runs give the same bits in whatever
order the store lists them."""
from __future__ import annotations

import itertools
import math

import pandas as pd

from cg.report.per_object import ARTIFACT, average, mean_ap, run_ap
from tests.report.pages_store import csv

# an object's AP in five seeds (reciprocal ranks); a float sum of them is 0.7873015873015872, ...873 or ...874
# depending on the order, and pandas' groupby mean moved with it
CUP = [1 / 12, 1 / 9, 1 / 7, 1 / 4, 1 / 5]


def test_the_mean_over_runs_does_not_depend_on_their_order() -> None:
    means = {average(list(order)).item() for order in itertools.permutations([pd.Series({"cup": ap}) for ap in CUP])}
    assert means == {math.fsum(CUP) / 5}


def test_each_object_is_averaged_over_the_runs_that_scored_it() -> None:
    mean = average([pd.Series({"fork": 1.0, "cup": 0.5}), pd.Series({"cup": 0.25})])
    assert mean.to_dict() == {"cup": 0.375, "fork": 1.0} and mean.index.tolist() == ["cup", "fork"]


def _artifacts(folder, rows: list[tuple[str, float]] | None) -> str:
    """A run's artifact folder (as a ``file:`` URI) holding ``rows`` as its per-object table, or none."""
    folder.mkdir()
    if rows is not None:
        (folder / ARTIFACT).write_text(csv(*zip(*rows)))  # the table a run logs, as the page fixtures write it
    return folder.as_uri()


def test_an_object_scored_several_times_in_one_run_is_averaged(tmp_path) -> None:
    uri = _artifacts(tmp_path / "run", [("cup", 1.0), ("cup", 0.5), ("fork", 0.25)])  # one row per image
    assert run_ap(uri).to_dict() == {"cup": 0.75, "fork": 0.25}


def test_runs_without_the_table_count_for_nothing(tmp_path) -> None:
    tables = {"b": [("cup", 0.5)], "a": None, "c": [("cup", 1.0)]}
    runs = pd.DataFrame({"run_id": list(tables),
                         "artifact_uri": [_artifacts(tmp_path / run, rows) for run, rows in tables.items()]})
    ap, found = mean_ap(runs)
    assert found == 2 and ap.to_dict() == {"cup": 0.75}
    ap, found = mean_ap(runs[runs["run_id"] == "a"])
    assert found == 0 and ap.empty
    assert mean_ap(runs.iloc[0:0])[1] == 0
