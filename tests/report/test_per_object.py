"""Per-object AP over seeds: the same runs give the same bits in whatever order the store lists them."""
from __future__ import annotations

import itertools
import math

import pandas as pd

from cg.report.per_object import average

# an object's AP in five seeds (reciprocal ranks); a float sum of them is 0.7873015873015872, ...873 or ...874
# depending on the order, and pandas' groupby mean moved with it
CUP = [1 / 12, 1 / 9, 1 / 7, 1 / 4, 1 / 5]


def test_the_mean_over_runs_does_not_depend_on_their_order() -> None:
    means = {average(list(order)).item() for order in itertools.permutations([pd.Series({"cup": ap}) for ap in CUP])}
    assert means == {math.fsum(CUP) / 5}


def test_each_object_is_averaged_over_the_runs_that_scored_it() -> None:
    mean = average([pd.Series({"fork": 1.0, "cup": 0.5}), pd.Series({"cup": 0.25})])
    assert mean.to_dict() == {"cup": 0.375, "fork": 1.0} and mean.index.tolist() == ["cup", "fork"]
