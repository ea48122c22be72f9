"""Fig. 6: Fourier sine-series coefficients of a record against frequency."""

import numpy as np

from ..exceptions import ManeuverError
from ..transforms import fourier_sine_coefficients
from ._base import check_kwargs, display_unit, style, subplots

__all__ = ["plot_fourier_coefficients"]


def plot_fourier_coefficients(data, t=None, *, column=None, ax=None, f_max_hz=15.0,
                              band_hz=(None, 3.0), mark_hz=(), deg=True, logy=False,
                              label=None, title=None, **kwargs):
    """Plot |b_k| of a record's Fourier sine series against frequency (Fig. 6).

    Parameters
    ----------
    data : sidlib.io.Maneuver or array_like
        A maneuver (``column`` is used) or the samples of one record.
    t : array_like, s, optional
        Sample times when ``data`` is an array.
    column : str, optional
        Column of a maneuver.  Default: a generic record's first output;
        for a rig maneuver ``theta``, since the paper plots the angle of
        attack, which on the rig is the pitch attitude.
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
        Show angles/rates in deg (the record is in rad).  A maneuver's
        column of another unit (``m/s^2``, ``N`` ...) is shown in its unit.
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

    Raises
    ------
    ManeuverError
        When the maneuver has no column ``column`` (naming its columns).
    """
    check_kwargs(kwargs, {"color", "marker", "markersize", "linestyle", "lw"},
                 "plot_fourier_coefficients")

    scale = np.rad2deg(1.0) if deg else 1.0
    unit = "deg" if deg else "rad"
    if hasattr(data, "data") and hasattr(data, "t"):
        if column is None:
            column = data.outputs[0] if data.is_generic and data.outputs else "theta"
        if column not in data.columns:
            raise ManeuverError(
                f"plot_fourier_coefficients: the record {data.name!r} has no column "
                f"{column!r}; its columns: {', '.join(data.columns)}",
                file=data.path, column=column)
        x, t, unit_name = data[column], data.t, column
        si = data.data_units.get(column)
        if si is not None and si not in ("rad", "rad/s", "rad/s^2"):
            scale, unit = 1.0, si            # not an angle: its own unit
        elif si is not None and deg:
            unit = display_unit(si)[0]       # deg, deg/s or deg/s²
        elif si is not None:
            unit = si
    else:
        if t is None:
            raise ValueError("t is required when data is an array")
        x, unit_name = np.asarray(data, float), None
    f, b = fourier_sine_coefficients(x, t)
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
        axis.set_ylabel(f"{name} [{unit}]" if unit else name)
        axis.set_title(title if title is not None
                       else "Fig. 6 Fourier sine series coefficients against frequency")
        if label:
            axis.legend()
    return fig
