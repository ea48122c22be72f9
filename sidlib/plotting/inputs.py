"""Input-design figures: multistep shapes (Fig. 4) and their energy spectra."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..inputs import (Multisine, energy_spectrum, multistep, multistep_duration_s,
                      signal_energy_spectrum)
from ..exceptions import InputError
from ._base import check_kwargs, style, subplots

__all__ = ["plot_inputs", "plot_input_spectrum"]

_LINE_KW = ("color", "linewidth", "linestyle", "alpha")


def _is_pattern(value):
    """True for a single user pattern such as [3, -2, 1, -1]."""
    if isinstance(value, (str, np.ndarray)) or not hasattr(value, "__iter__"):
        return False
    items = list(value)
    return bool(items) and all(isinstance(v, (int, np.integer)) for v in items)


def _as_items(inputs):
    """Normalise ``inputs`` to a list of (label, shape-or-signal)."""

    if hasattr(inputs, "columns") and hasattr(inputs, "meta"):   # a Maneuver: a record
        raise InputError("plot_inputs and plot_input_spectrum draw input designs (shape "
                         "names, patterns, signals); a recorded maneuver is drawn by "
                         "sidlib.plotting.plot_maneuver, its spectrum by "
                         "plot_fourier_coefficients")
    if isinstance(inputs, Mapping):
        return list(inputs.items())
    if isinstance(inputs, (str, np.ndarray, Multisine)) or _is_pattern(inputs):
        inputs = [inputs]
    items = []
    for value in inputs:
        if isinstance(value, str):
            label = value
        elif isinstance(value, Multisine):
            label = f"multisine ({value.phase_method})"
        elif isinstance(value, np.ndarray):
            label = f"signal {len(items) + 1}"
        else:
            label = " ".join(f"{v:+d}" for v in value)
        items.append((label, value))
    return items


def _is_signal(value):

    return isinstance(value, (np.ndarray, Multisine))


def _width(pulse_width_s, label):
    if isinstance(pulse_width_s, Mapping):
        return pulse_width_s[label]
    if pulse_width_s is None:
        raise TypeError(f"pulse_width_s is required for the multistep shape {label!r}")
    return pulse_width_s


def plot_inputs(inputs, t_s=None, *, pulse_width_s=None, amplitude=1.0, start_s=0.5,
                dt_s=0.005, unit="-", title=None, ax=None, **kwargs):
    """Plot input time histories on stacked axes (Fig. 4).

    Parameters
    ----------
    inputs : str, sequence or mapping
        A multistep shape (``"3-2-1-1"`` or ``[3, -2, 1, -1]``), a list of
        them, or a mapping label -> shape. Entries that are ndarrays or
        :class:`sidlib.inputs.Multisine` are sampled signals on ``t_s``
        (sweeps, multisines).
    t_s : array_like, optional
        Sample times [s] of the signal entries, and of the shapes if given.
    pulse_width_s : float or mapping, optional
        Pulse width Δt [s] of the multistep shapes (a mapping gives one per
        label); required when a shape is plotted.
    amplitude : float, default 1.0
        Pulse height of the shapes (unit ``unit``).
    start_s : float, default 0.5
        Start of the first pulse [s].
    dt_s : float, default 0.005
        Sampling step for drawing the shapes when ``t_s`` is not given [s].
    unit : str, default "-"
        Unit of the inputs for the axis labels (e.g. ``"deg"``).
    title : str, optional
        Figure title.
    ax : sequence of matplotlib.axes.Axes, optional
        One axes per input to draw into.
    **kwargs
        Line properties: ``color``, ``linewidth``, ``linestyle``, ``alpha``.

    Returns
    -------
    matplotlib.figure.Figure
    """


    check_kwargs(kwargs, _LINE_KW, "plot_inputs")
    items = _as_items(inputs)
    if t_s is None:
        longest = max(multistep_duration_s(v, _width(pulse_width_s, k))
                      for k, v in items if not _is_signal(v)) if any(
            not _is_signal(v) for _, v in items) else 1.0
        t_shapes = np.arange(0.0, 2 * start_s + longest + dt_s / 2, dt_s)
    else:
        t_shapes = np.asarray(t_s, dtype=float)
    with style():
        fig, axes = subplots(len(items), 1, ax=ax, sharex=True,
                             figsize=(7.0, 1.4 + 1.1 * len(items)))
        axes = np.atleast_1d(axes)
        for axis, (label, value) in zip(axes, items):
            if _is_signal(value):
                if t_s is None:
                    raise TypeError(f"t_s is required to plot the signal {label!r}")
                axis.plot(np.asarray(t_s, float), np.asarray(value, float), **kwargs)
            else:
                u = multistep(value, t_shapes, pulse_width_s=_width(pulse_width_s, label),
                              amplitude=amplitude, start_s=start_s)
                axis.plot(t_shapes, u, drawstyle="steps-post", **kwargs)
            axis.axhline(0.0, color="0.5", linewidth=0.6)
            axis.set_ylabel(f"u [{unit}]")
            axis.set_title(label, loc="left", fontsize="medium")
        axes[-1].set_xlabel("time [s]")
        if title:
            fig.suptitle(title)
        if ax is None:
            fig.tight_layout()
    return fig


def plot_input_spectrum(inputs, t_s=None, *, pulse_width_s=None, f_max_hz=None,
                        fn_hz=None, normalize=True, fraction=None, n_points=801,
                        xscale="linear", pad=1, title=None, ax=None, **kwargs):
    """Plot the energy spectra |U(f)|² of inputs, normalised to their peaks.

    Parameters
    ----------
    inputs : str, sequence or mapping
        As for :func:`plot_inputs`: multistep shapes (closed-form spectrum,
        :func:`sidlib.inputs.energy_spectrum`) and/or sampled signals on
        ``t_s`` (FFT, :func:`sidlib.inputs.signal_energy_spectrum`).
    t_s : array_like, optional
        Sample times [s] of the signal entries.
    pulse_width_s : float or mapping, optional
        Pulse width Δt [s] of the shapes (one per label with a mapping).
    f_max_hz : float, optional
        Upper end of the frequency axis [Hz]; default 1/Δt of the shortest
        pulse (the first zero common to all multisteps), or the Nyquist
        frequency for signals only.
    fn_hz : float or sequence of float, optional
        Natural frequencies [Hz] to mark with vertical lines.
    normalize : bool, default True
        Divide each spectrum by its own maximum.
    fraction : float, optional
        Draw a horizontal line at this fraction of the peak (with
        ``normalize``), e.g. 0.5 for the half-power level.
    n_points : int, default 801
        Frequency points of the closed-form spectra.
    xscale : {"linear", "log"}, default "linear"
        Frequency axis scale; ``"log"`` shows the band width in octaves.
    pad : int, default 1
        Zero-padding factor of the FFT of signal entries; 1 keeps the
        record's own grid 1/T, on which a multisine's spectrum is exactly
        flat in its band and zero outside.
    title : str, optional
        Axes title.
    ax : matplotlib.axes.Axes, optional
        Axes to draw into.
    **kwargs
        Line properties: ``linewidth``, ``linestyle``, ``alpha``. Without
        ``linestyle`` the lines cycle through solid, dashed, dash-dot and
        dotted, so shapes with equal spectra (3-2-1-1 and 1-1-2-3) stay
        visible.

    Returns
    -------
    matplotlib.figure.Figure
    """


    check_kwargs(kwargs, ("linewidth", "linestyle", "alpha"), "plot_input_spectrum")
    items = _as_items(inputs)
    shapes = [(k, v) for k, v in items if not _is_signal(v)]
    if f_max_hz is None:
        if shapes:
            f_max_hz = 1.0 / min(_width(pulse_width_s, k) for k, _ in shapes)
        elif t_s is not None:
            t = np.asarray(t_s, float)
            f_max_hz = 0.5 * (t.size - 1) / (t[-1] - t[0])
        else:
            raise TypeError("t_s is required to plot the spectrum of a signal")
    if xscale not in ("linear", "log"):
        raise ValueError(f"xscale must be 'linear' or 'log', got {xscale!r}")
    f_min = 0.0 if xscale == "linear" else float(f_max_hz) / 200.0
    f_grid = np.linspace(f_min, float(f_max_hz), int(n_points))
    styles = ("-", "--", "-.", ":")
    with style():
        fig, axis = subplots(1, 1, ax=ax)
        for i, (label, value) in enumerate(items):
            if _is_signal(value):
                if t_s is None:
                    raise TypeError(f"t_s is required to plot the signal {label!r}")
                f, e = signal_energy_spectrum(np.asarray(value, float), t_s, pad=pad)
                keep = (f <= f_max_hz) & (f >= f_min)
                f, e = f[keep], e[keep]
            else:
                f = f_grid
                e = energy_spectrum(value, f, pulse_width_s=_width(pulse_width_s, label))
            if normalize:
                e = e / e.max()
            line_kw = {"linestyle": styles[i % len(styles)], **kwargs}
            axis.plot(f, e, label=label, **line_kw)
        if fn_hz is not None:
            for i, fn in enumerate(np.atleast_1d(fn_hz)):
                axis.axvline(fn, color="k", linestyle="--", linewidth=0.8,
                             label="$f_n$" if i == 0 else None)
        if fraction is not None:
            axis.axhline(fraction, color="0.4", linestyle=":", linewidth=0.8,
                         label=f"{fraction:g} of peak")
        axis.set_xscale(xscale)
        axis.set_xlim(f_min if xscale == "linear" else f_grid[0], float(f_max_hz))
        axis.set_xlabel("frequency [Hz]")
        axis.set_ylabel("|U(f)|² / max [-]" if normalize else "|U(f)|² [unit² s²]")
        if title:
            axis.set_title(title)
        axis.legend()
    return fig
