"""Every figure is written as a PNG that is not blank, and with several runs every axis overlays
one line per run with a legend (as h0 = +1 against h0 = -1 in the paper's Figs. 2 and 3)."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.image import imread

from gcs_hybrid.review.plots import PLOTS, fig_attitude, fig_position, write_plots
from gcs_hybrid.review.run_reader import read_run
from tests import review_synthetic as syn

#: Its module-scoped fixtures are computed once: the whole module on one worker.
pytestmark = pytest.mark.xdist_group("test_review_plots")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("plots")
    return [read_run(syn.write_run(base / name, h0=h0).path)
            for name, h0 in (("hpos", 1), ("hneg", -1))]


def test_every_figure_is_written_and_not_blank(runs, tmp_path):
    written = write_plots(runs[:1], tmp_path)
    assert set(written) == {name for name, _ in PLOTS}
    for name, path in written.items():
        img = imread(path)[..., :3]
        assert img.shape[0] > 300 and img.shape[1] > 300, name
        assert np.ptp(img) > 0.5 and img.std() > 0.02, f"{name}.png is blank"
        rgb = np.round(255 * img).astype(np.int32) @ np.array([1 << 16, 1 << 8, 1])
        assert len(np.unique(rgb)) > 50, f"{name}.png has hardly any colours"


def test_the_overlay_has_one_line_per_run_on_every_axis(runs):
    labels = [r.label for r in runs]
    assert labels == ["hpos (h0 = +1)", "hneg (h0 = -1)"]
    for fig in (fig_attitude(runs), fig_position(runs)):
        axes = fig.axes
        assert len(axes) == 3
        for ax in axes:
            assert sorted(ln.get_label() for ln in ax.get_lines()
                          if ln.get_label() in labels) == sorted(labels)
        legend = [t.get_text() for t in axes[0].get_legend().get_texts()]
        assert set(labels) <= set(legend)


def test_the_position_figure_draws_the_reference_once(runs):
    ax = fig_position(runs).axes[0]
    assert [ln.get_label() for ln in ax.get_lines()].count("reference") == 1


def test_yaw_is_unwrapped(runs):
    yaw = fig_attitude(runs[:1]).axes[2].get_lines()[0].get_ydata()
    assert yaw.max() == pytest.approx(np.degrees(5.0), rel=1e-9)  # 286 deg, not wrapped to 180
