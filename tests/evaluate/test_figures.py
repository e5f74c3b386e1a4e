"""The confusion heatmaps: real PNG bytes of the promised size, the same bytes for the same counts, every
non-zero count written in its cell, colours the share of the true room's objects."""
import io

import numpy as np
import pandas as pd
from PIL import Image

from cg.evaluate.figures import confusion_figure, confusions_figure, png

ROOMS = ["kitchen", "bathroom", "bedroom", "garage"]
COUNTS = pd.DataFrame([[3, 1, 0, 0], [0, 2, 0, 2], [1, 0, 0, 0], [0, 0, 0, 5]], index=ROOMS, columns=ROOMS)


def test_a_run_heatmap_is_a_deterministic_png_of_8_by_7_inches():
    first, again = png(confusion_figure(COUNTS, "test")), png(confusion_figure(COUNTS, "test"))
    assert first.startswith(b"\x89PNG\r\n\x1a\n") and first == again
    assert Image.open(io.BytesIO(first)).size == (800, 700)  # 100 dpi
    other = COUNTS.copy()
    other.iloc[0, 0] = 2
    assert png(confusion_figure(other, "test")) != first


def test_each_nonzero_count_is_written_in_its_cell_and_colours_are_row_shares():
    figure = confusion_figure(COUNTS, "test")
    heat = figure.axes[0]
    written = {(round(t.get_position()[1]), round(t.get_position()[0])): t.get_text() for t in heat.texts}
    expected = {(r, c): str(v) for (r, c), v in np.ndenumerate(COUNTS.to_numpy()) if v}
    assert written == expected
    share = heat.images[0].get_array()
    assert np.allclose(share, [[0.75, 0.25, 0, 0], [0, 0.5, 0, 0.5], [1, 0, 0, 0], [0, 0, 0, 1]])
    assert [t.get_text() for t in heat.get_yticklabels()] == ROOMS
    assert heat.get_xlabel() == "top-1 room" and heat.get_ylabel() == "true room"


def test_panels_share_one_colour_bar_and_a_width_per_panel():
    figure = confusions_figure([("a", COUNTS), ("b", COUNTS * 2), ("c", COUNTS)])
    heats = [ax for ax in figure.axes if ax.images]
    assert [ax.get_title() for ax in heats] == ["a", "b", "c"] and len(figure.axes) == 4  # three panels, one bar
    assert Image.open(io.BytesIO(png(figure))).size == (2200, 700)
    widths = {round(ax.get_position().width, 3) for ax in heats}
    assert len(widths) == 1  # the bar takes no panel's width
    assert np.allclose(heats[1].images[0].get_array(), heats[0].images[0].get_array())  # shares, not counts
