"""Fig. 6: Fourier sine-series coefficients of a record against frequency."""

import numpy as np

from ..transforms import fourier_sine_coefficients
from ._base import check_kwargs, style, subplots

__all__ = ["plot_fourier_coefficients"]


def plot_fourier_coefficients(data, t=None, *, column="theta", ax=None, f_max_hz=15.0,
                              band_hz=(None, 3.0), mark_hz=(), deg=True, logy=False,
                              label=None, title=None, **kwargs):
    """Plot |b_k| of a record's Fourier sine series against frequency (Fig. 6).

    Parameters
    ----------
    data : sidlib.io.Maneuver or array_like
        A maneuver (``column`` is used) or the samples of one record.
    t : array_like, s, optional
        Sample times when ``data`` is an array.
    column : str
        Column of a maneuver; the paper plots the angle of attack, which on
        the rig is the pitch attitude ``theta``.
    ax : matplotlib.axes.Axes, optional
        Axes to draw into.
    f_max_hz : float, Hz
        Upper limit of the frequency axis.
    band_hz : (float or None, float or None), Hz
        Frequencies marked by vertical lines (default the 3 Hz upper limit
        of the analysis band); None entries are skipped.
    mark_hz : sequence of float, Hz
        Other frequencies to mark (red, dash-dotted), e.g. a structural mode
        read off the spectrum.
    deg : bool
        Show angles/rates in deg (the record is in rad).
    logy : bool
        Logarithmic coefficient axis.
    label : str, optional
        Legend label.
    title : str, optional
        Axes title (default the paper's caption).
    **kwargs
        ``color``, ``marker``, ``markersize``, ``linestyle`` for the
        coefficients; anything else is a TypeError.

    Returns
    -------
    matplotlib.figure.Figure
    """
    check_kwargs(kwargs, {"color", "marker", "markersize", "linestyle", "lw"},
                 "plot_fourier_coefficients")

    if hasattr(data, "data") and hasattr(data, "t"):
        x, t, unit_name = data[column], data.t, column
    else:
        if t is None:
            raise ValueError("t is required when data is an array")
        x, unit_name = np.asarray(data, float), None
    f, b = fourier_sine_coefficients(x, t)
    scale = np.rad2deg(1.0) if deg else 1.0
    unit = "deg" if deg else "rad"
    line_kw = dict(color="C0", marker=".", markersize=3, linestyle="none")
    line_kw.update(kwargs)
    keep = f <= f_max_hz
    with style():
        fig, axis = subplots(ax=ax)
        axis.plot(f[keep], np.abs(b[keep]) * scale, label=label, **line_kw)
        for fb in band_hz or ():
            if fb is not None:
                axis.axvline(fb, color="0.5", lw=0.8, ls="--")
        for fm in mark_hz or ():
            axis.axvline(fm, color="C3", lw=0.8, ls="-.")
        if logy:
            axis.set_yscale("log")
        axis.set_xlim(0, f_max_hz)
        axis.set_xlabel("frequency [Hz]")
        name = f"|b_k| of {unit_name}" if unit_name else "|b_k|"
        axis.set_ylabel(f"{name} [{unit}]")
        axis.set_title(title if title is not None
                       else "Fig. 6 Fourier sine series coefficients against frequency")
        if label:
            axis.legend()
    return fig
