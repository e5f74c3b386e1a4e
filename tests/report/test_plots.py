"""The report's figures drawn from hand-made frames: each mark where the numbers put it, nothing left out."""
import matplotlib
import numpy as np
import pandas as pd
import pytest
from matplotlib.container import ErrorbarContainer

from cg.evaluate.figures import png
from cg.report.plots import bars_figure, heatmaps_figure, lines_figure

CURVE = pd.DataFrame({"x": [1.0, 0.1, 0.01], "mean": [0.3, 0.5, 0.4], "std": [0.01, 0.02, 0.03], "n": [3, 3, 3]})


def test_lines_are_means_against_the_axis_sorted_with_their_std_as_error_bars():
    figure = lines_figure({"test mAP": CURVE, "val mAP": CURVE.assign(mean=CURVE["mean"] + 0.1)}, "T", "T ablation",
                          log_x=True)
    (ax,) = figure.axes
    test, val = (c.lines[0] for c in ax.containers)  # each curve's errorbar container: line, caps, bars
    assert test.get_xdata().tolist() == [0.01, 0.1, 1.0] and test.get_ydata().tolist() == [0.4, 0.5, 0.3]
    assert np.allclose(val.get_ydata(), [0.5, 0.6, 0.4])
    (bars,) = ax.containers[0].lines[2]  # the vertical error segments, in the sorted order
    assert np.allclose([seg[:, 1] for seg in bars.get_segments()], [[0.37, 0.43], [0.48, 0.52], [0.29, 0.31]])
    assert ax.get_xscale() == "log" and ax.get_xlabel() == "T" and ax.get_title() == "T ablation"
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["test mAP", "val mAP"]
    assert lines_figure({"test mAP": CURVE}, "K", "K").axes[0].get_xscale() == "linear"


def test_heatmaps_write_every_value_in_its_cell_and_one_colour_bar_per_panel():
    grid = pd.DataFrame([[0.1, np.nan], [0.3, 0.4]], index=pd.Index(["gcn", "mlp"], name="model"),
                        columns=pd.Index(["paper", "binary"], name="edges"))
    figure = heatmaps_figure([("by model", grid), ("again", grid * 2)], "The grid")
    panels = [ax for ax in figure.axes if ax.get_title()]
    assert [ax.get_title() for ax in panels] == ["by model", "again"] and len(figure.axes) == 4  # + 2 colour bars
    texts = {(round(t.get_position()[0]), round(t.get_position()[1])): t.get_text() for t in panels[0].texts}
    assert texts == {(0, 0): "0.100", (1, 0): "-", (0, 1): "0.300", (1, 1): "0.400"}  # (column, row)
    assert [t.get_text() for t in panels[0].get_xticklabels()] == ["paper", "binary"]
    assert [t.get_text() for t in panels[0].get_yticklabels()] == ["gcn", "mlp"]
    assert (panels[0].get_xlabel(), panels[0].get_ylabel()) == ("edges", "model")
    np.testing.assert_array_equal(panels[1].images[0].get_array().filled(np.nan), (grid * 2).to_numpy())
    assert figure.get_suptitle() == "The grid"


def frame(rows):
    return pd.DataFrame(rows, columns=["group", "bar", "mean", "low", "high"])


def test_bars_sit_in_their_slot_of_their_group_with_asymmetric_intervals():
    groups, bars = ["ViT", "RN50", "ConvNeXt"], ["zero-shot", "ours"]
    housekeep = frame([("ViT", "zero-shot", 0.44, 0.40, 0.50), ("RN50", "ours", 0.46, 0.41, 0.48)])
    nested = frame([("ConvNeXt", "ours", 0.70, 0.65, 0.72)])
    figure = bars_figure([("Housekeep", housekeep), ("nested CV", nested)], groups, bars, "test mAP", "Unseen")
    top, bottom = figure.axes  # one column of panels, nothing else
    assert (top.get_title(), bottom.get_title()) == ("Housekeep", "nested CV")
    assert top.get_position().y0 > bottom.get_position().y1  # stacked vertically, one column
    drawn = {(round(p.get_x() + p.get_width() / 2, 3), round(p.get_height(), 3)) for p in top.patches}
    width = 0.84 / 2
    assert drawn == {(round(0 - 0.42 + width * 0.5, 3), 0.44), (round(1 - 0.42 + width * 1.5, 3), 0.46)}
    errors = [c for c in top.containers if isinstance(c, ErrorbarContainer)]
    segments = [seg[:, 1] for c in errors for seg in c.lines[2][0].get_segments()]
    assert sorted(map(tuple, np.round(segments, 3))) == [(0.40, 0.50), (0.41, 0.48)]
    assert top.get_xlim() == (-0.5, 2.5) and [t.get_text() for t in top.get_xticklabels()] == groups
    assert top.get_ylabel() == "test mAP" and bottom.get_ylim() == top.get_ylim()  # one y scale for both
    colours = {p.get_facecolor() for p in bottom.patches}
    assert colours == {matplotlib.colormaps["tab20"](1)}  # "ours" keeps its colour in every panel
    assert [t.get_text() for t in figure.legends[0].get_texts()] == bars
    assert figure.get_suptitle() == "Unseen"


@pytest.mark.parametrize("draw", [
    lambda: lines_figure({"test mAP": CURVE}, "K", "K"),
    lambda: bars_figure([("a", frame([("ViT", "ours", 0.5, 0.4, 0.6)]))], ["ViT"], ["ours"], "mAP", "t"),
], ids=["lines", "bars"])
def test_a_figure_is_the_same_png_each_time(draw):
    first = png(draw())
    assert first[:8] == b"\x89PNG\r\n\x1a\n" and png(draw()) == first
