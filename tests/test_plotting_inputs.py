"""sidlib.plotting.inputs: Fig. 4 shapes and input energy spectra (Agg backend)."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from numpy.testing import assert_allclose  # noqa: E402

import sidlib.plotting as splt  # noqa: E402
from sidlib.inputs import (  # noqa: E402
    energy_spectrum, frequency_sweep, multisine, multistep_duration_s)

SHAPES = ["doublet", "3-2-1-1", "1-1-2-3", "1-1-2"]


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def test_plot_inputs_draws_one_axes_per_shape_with_units():
    rc_before = dict(matplotlib.rcParams)
    fig = splt.plot_inputs(SHAPES, pulse_width_s=0.3, amplitude=2.0, unit="deg")
    assert isinstance(fig, matplotlib.figure.Figure)
    axes = fig.axes
    assert len(axes) == 4
    assert [ax.get_title(loc="left") for ax in axes] == SHAPES
    assert axes[-1].get_xlabel() == "time [s]"
    assert all(ax.get_ylabel() == "u [deg]" for ax in axes)
    # the drawn 3-2-1-1 has its height and its length
    x, y = axes[1].lines[0].get_data()
    assert_allclose([y.max(), y.min()], [2.0, -2.0])
    nonzero = x[y != 0]
    assert_allclose(nonzero[-1] - nonzero[0], multistep_duration_s("3-2-1-1", 0.3), atol=0.01)
    assert dict(matplotlib.rcParams) == rc_before      # no global style change


def test_plot_inputs_accepts_user_patterns_signals_and_given_axes():
    t = np.arange(0.0, 10.0, 0.01)
    sweep = frequency_sweep(t, f0_hz=0.2, f1_hz=3.0)
    ms = multisine(t, band_hz=(0.2, 3.0))
    fig0, axes = plt.subplots(3, 1)
    fig = splt.plot_inputs({"user": [2, -1, -1, 2], "sweep": sweep, "multisine": ms}, t,
                           pulse_width_s=0.3, ax=axes, color="k")
    assert fig is fig0
    assert_allclose(axes[1].lines[0].get_ydata(), sweep)
    single = splt.plot_inputs([3, -2, 1, -1], pulse_width_s=0.2)
    assert len(single.axes) == 1


def test_plot_inputs_rejects_unknown_keywords():
    with pytest.raises(TypeError, match="bogus"):
        splt.plot_inputs("doublet", pulse_width_s=0.3, bogus=1)


def test_plot_input_spectrum_normalised_and_marks_fn():
    fig = splt.plot_input_spectrum(SHAPES, pulse_width_s=0.3, fn_hz=1.17, fraction=0.5)
    ax = fig.axes[0]
    assert ax.get_xlabel() == "frequency [Hz]"
    lines = {ln.get_label(): ln for ln in ax.lines}
    for shape in SHAPES:
        f, e = lines[shape].get_data()
        assert_allclose(e.max(), 1.0, rtol=1e-12)
        expected = energy_spectrum(shape, f, pulse_width_s=0.3)
        assert_allclose(e, expected / expected.max(), rtol=1e-12)
    assert_allclose(ax.get_xlim(), (0.0, 1 / 0.3))
    assert_allclose(lines["$f_n$"].get_xdata(), [1.17, 1.17])


def test_plot_input_spectrum_of_signals_and_log_axis():
    t = np.arange(0.0, 20.0, 0.01)
    ms = multisine(t, band_hz=(0.5, 2.0))
    fig = splt.plot_input_spectrum({"multisine": ms, "doublet": "doublet"}, t,
                                   pulse_width_s=0.3, f_max_hz=4.0, xscale="log",
                                   normalize=False)
    ax = fig.axes[0]
    assert ax.get_xscale() == "log"
    f, e = ax.lines[0].get_data()
    assert f.max() <= 4.0
    assert f[np.argmax(e)] > 0.4 and f[np.argmax(e)] < 2.1   # energy where the band is


def test_plot_input_spectrum_per_shape_pulse_widths():
    fig = splt.plot_input_spectrum({"elevator 3-2-1-1": "3-2-1-1", "aileron doublet": "doublet"},
                                   pulse_width_s={"elevator 3-2-1-1": 0.3,
                                                  "aileron doublet": 0.15})
    assert_allclose(fig.axes[0].get_xlim()[1], 1 / 0.15)


def test_a_recorded_maneuver_is_pointed_to_the_record_figures():
    import sidlib as sid
    from sidlib.exceptions import InputError
    m = sid.datasets.load_maneuver("hawk", "pitch_3211")
    for plot in (splt.plot_inputs, splt.plot_input_spectrum):
        with pytest.raises(InputError, match="plot_maneuver"):
            plot(m)
