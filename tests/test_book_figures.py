"""save_figure's one tight box (issue 12: the book faster) against matplotlib's own tight save.

:func:`sidlib.book.save_figure` draws a figure once without rendering, takes
its tight box and saves every format with it, instead of letting ``savefig``
lay the figure out again for each format.  The PNG must be the very bytes
``savefig(bbox_inches="tight")`` writes, the fall-backs must trigger where the
shortcut does not hold (an active layout engine, an axes locator), and the
figure must be left as it was given.
"""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.layout_engine import PlaceHolderLayoutEngine  # noqa: E402
from matplotlib.transforms import Bbox  # noqa: E402

import sidlib as sid  # noqa: E402
from sidlib import book  # noqa: E402


def _figure(layout=None, tight=True, locator=False, callback=False):
    """A multi-panel figure like the book's: shared columns, log axes, long labels."""
    fig, axes = plt.subplots(3, 2, sharex="col", figsize=(7, 5), layout=layout)
    t = np.linspace(0.1, 10, 400)
    for i, ax in enumerate(axes.flat):
        ax.plot(t, np.sin((i + 1) * t), lw=0.8, label="measured")
        ax.plot(t, np.cos((i + 1) * t), ls="--", label="model")
        ax.set_ylabel(f"signal {i} [deg/s]")
        if i % 2:
            ax.set_xscale("log")
    axes[0, 0].legend(loc="best")
    twin = axes[2, 0].twinx()
    twin.plot(t, t ** 2, color="k")
    twin.set_ylabel("a twin axis [m]")
    axes[1, 1].annotate("peak", xy=(1.0, 1.0), xytext=(3.0, 1.5), arrowprops={"arrowstyle": "->"})
    fig.align_ylabels(axes[:, 0])
    axes[0, 0].set_title("a title that sticks out of the axes on the left side")
    fig.suptitle("Fig. 99  test figure")
    if tight:
        fig.tight_layout()
    if callback:    # a draw event callback that moves an artist: only a draw settles the figure
        fig.canvas.mpl_connect("draw_event", lambda event: fig.suptitle("moved at draw", x=0.1))
    if locator:     # an axes placed by a locator at each draw (as colorbars of some layouts)
        extra = fig.add_axes((0.8, 0.8, 0.1, 0.1))
        extra.plot([0, 1], [1, 0])
        extra.set_axes_locator(lambda ax, renderer: Bbox.from_bounds(0.75, 0.75, 0.15, 0.15))
    return fig


def _general_png(fig, path, dpi):
    """The PNG matplotlib's own tight save writes."""
    fig.savefig(path, bbox_inches="tight", dpi=dpi)
    return path.read_bytes()


@pytest.mark.parametrize("layout, tight, locator", [(None, True, False), (None, False, False)])
def test_one_tight_box_writes_the_png_savefig_writes(tmp_path, layout, tight, locator):
    expected = _general_png(_figure(layout, tight, locator), tmp_path / "general.png", 200)
    fig = _figure(layout, tight, locator)
    assert book._tight_box(fig, 200) is not None, "the fast path applies"
    engine, dpi = fig.get_layout_engine(), fig.dpi
    saved = book.save_figure(fig, "fig_99_test", tmp_path / "out", caption="c", close=False)
    assert (tmp_path / "out" / "fig_99_test.png").read_bytes() == expected
    svg = (tmp_path / "out" / "fig_99_test.svg").read_text()
    assert svg.startswith("<?xml") and "Fig. 99" in svg
    # the figure as it was given: its layout engine and resolution
    assert fig.get_layout_engine() is engine and fig.dpi == dpi
    assert isinstance(engine, PlaceHolderLayoutEngine) == tight
    assert saved.display_dpi == dpi
    plt.close("all")


@pytest.mark.parametrize("layout, tight, locator, callback", [("constrained", False, False, False),
                                                              ("tight", False, False, False),
                                                              (None, True, True, False),
                                                              (None, True, False, True)])
def test_one_box_does_not_hold_with_an_engine_a_locator_or_a_draw_callback(layout, tight, locator,
                                                                           callback):
    fig = _figure(layout, tight, locator, callback)
    assert book._tight_box(fig, 200) is None, "a layout engine, a locator, a draw callback: general path"
    plt.close("all")


def test_the_fall_back_saves_what_savefig_saves(tmp_path):
    # one case end to end (the others take the same savefig call): a constrained layout
    expected = _general_png(_figure("constrained", False), tmp_path / "general.png", 200)
    fig = _figure("constrained", False)
    sid.book.save_figure(fig, "fig_99_test", tmp_path / "out", caption="c")
    assert (tmp_path / "out" / "fig_99_test.png").read_bytes() == expected
    assert (tmp_path / "out" / "fig_99_test.svg").stat().st_size > 0
    plt.close("all")
