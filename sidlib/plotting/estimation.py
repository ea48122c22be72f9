"""Figures of the estimation stage: Figs. 10 and 11 of the paper.

* :func:`plot_fit` — measured and identified responses over time (Fig. 10);
* :func:`plot_residuals` — residuals and their power spectra (Fig. 11);
* :func:`plot_frequency_fit` — measured and model Fourier transforms on the
  analysis band.

Each takes one :class:`~sidlib.results.EstimationResult` (or a list, one
column per result, for Figs. 10–11 over the three surfaces), then
``*, ax=None, **kwargs``, draws inside the house style and returns the
Figure.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import welch

from ..exceptions import InputError
from ._base import check_kwargs, display_unit, measured_vs_model, style, subplots

__all__ = ["plot_fit", "plot_frequency_fit", "plot_residuals"]



def _as_list(results):
    return list(results) if isinstance(results, (list, tuple)) else [results]


def _unit(result, name):
    """(label unit, scale) for an output, showing angles in degrees."""
    mo = result.model_object
    units = dict(getattr(mo, "output_units", None) or {})
    u = units.get(name)
    if u is None:
        u = {"theta": "rad", "phi": "rad", "psi": "rad", "alpha": "rad",
             "p": "rad/s", "q": "rad/s", "r": "rad/s", "V": "m/s"}.get(name, "")
    return display_unit(u)


def _need(result, attr, what):
    """Refuse a result without its time responses, saying why it has none and where to get them.

    A result read from JSON (``EstimationResult.from_json``) keeps the
    estimates and their errors, not the time series of the fit.
    """
    if getattr(result, attr) is not None:
        return
    predict = ("; or predict the record with the result's model: "
               "sidlib.validation.validate(result, maneuver), drawn by plot_validation"
               if getattr(result, "model_object", None) is not None else "")
    raise InputError(
        f"{what}: the result holds no time responses ({attr}); a result read from JSON "
        f"(EstimationResult.from_json) keeps only the estimates. Re-fit the record with "
        f"sidlib.estimate for them{predict}")


def plot_fit(results, *, ax=None, **kwargs):
    """Measured and identified responses over time (Fig. 10).

    Parameters
    ----------
    results : EstimationResult or list of EstimationResult
        Results with time-domain ``measured`` and ``outputs``; one column of
        axes per result, one row per output.
    ax : array of matplotlib Axes, optional
        Axes to draw into, shape (n_outputs, n_results).
    **kwargs
        ``title`` (str) for the figure; ``labels`` (pair of str) for the
        measured and identified lines.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    InputError
        For a result without time responses (one read from JSON), saying
        how to get them.
    """

    check_kwargs(kwargs, {"title", "labels"}, "plot_fit")
    res = _as_list(results)
    for r in res:
        _need(r, "measured", "plot_fit")
    labels = kwargs.get("labels", ("measured", "identified"))
    panels = [(f"{r.maneuver or r.model} ({r.method})", r.measured, r.outputs,
               lambda name, r=r: _unit(r, name)) for r in res]
    with style():
        fig = measured_vs_model(panels, ax=ax, labels=labels)
        if "title" in kwargs:
            fig.suptitle(kwargs["title"])
        fig.tight_layout()
    return fig


def plot_residuals(results, *, ax=None, **kwargs):
    """Residuals and their power spectral densities (Fig. 11).

    Parameters
    ----------
    results : EstimationResult or list of EstimationResult
        Results with time-domain ``residuals``.  One row per output of each
        result (the results one after the other), with the residual time
        history on the left and its Welch power spectral density on the
        right, so that 3 results of 2 outputs read as a 6 x 2 grid.
    ax : array of matplotlib Axes, optional
        Shape (total outputs, 2).
    **kwargs
        ``nperseg`` (int, Welch segment length, default 256); ``title``.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    InputError
        For a result without time responses (one read from JSON), saying
        how to get them.
    """

    check_kwargs(kwargs, {"nperseg", "title"}, "plot_residuals")
    res = _as_list(results)
    for r in res:
        _need(r, "residuals", "plot_residuals")
    rows = [(r, name) for r in res for name in r.residuals.columns]
    with style():
        fig, axes = subplots(len(rows), 2, ax=ax, figsize=(8.5, 1.55 * len(rows) + 0.6),
                             sharex="col")
        axes = np.asarray(axes, dtype=object).reshape(len(rows), 2)
        for i, (r, name) in enumerate(rows):
            t = r.residuals.index.to_numpy()
            fs = 1.0 / float(t[1] - t[0])
            u, k = _unit(r, name)
            v = k * r.residuals[name].to_numpy()
            a, b = axes[i]
            a.plot(t, v, lw=0.7)
            a.set_ylabel(f"v_{name} [{u}]" if u else f"v_{name}")
            f, P = welch(v, fs=fs, nperseg=min(int(kwargs.get("nperseg", 256)), v.size))
            b.semilogy(f, P, lw=0.8)
            b.set_ylabel(f"PSD [{u}²/Hz]" if u else "PSD [1/Hz]")
            if r.band_hz is not None:
                b.axvspan(*r.band_hz, color="0.9", zorder=0)
            if i == 0 or rows[i - 1][0] is not r:
                a.set_title(f"{r.maneuver or r.model}: residuals", loc="left")
                b.set_title("power spectrum", loc="left")
        axes[-1, 0].set_xlabel("time [s]")
        axes[-1, 1].set_xlabel("frequency [Hz]")
        if "title" in kwargs:
            fig.suptitle(kwargs["title"])
        fig.tight_layout()
    return fig


def plot_frequency_fit(result, *, ax=None, **kwargs):
    """Magnitudes of the measured and model Fourier transforms on the band.

    Parameters
    ----------
    result : EstimationResult
        A frequency-domain result (``measured_f`` and ``outputs_f``).
    ax : array of matplotlib Axes, optional
        One per output (or equation).
    **kwargs
        ``title`` (str).

    Returns
    -------
    matplotlib.figure.Figure
    """

    check_kwargs(kwargs, {"title"}, "plot_frequency_fit")
    if result.measured_f is None:
        raise InputError(
            "plot_frequency_fit: the result holds no Fourier transforms (measured_f): a "
            "time-domain fit (tdoe, fem) has none, and a result read from JSON "
            "(EstimationResult.from_json) keeps only the estimates; fit the record with "
            "method='fdoe' or 'fdee' for them")
    cols = list(result.measured_f.columns)
    with style():
        fig, axes = subplots(len(cols), 1, ax=ax, figsize=(6.0, 1.9 * len(cols) + 0.5))
        axes = np.atleast_1d(np.asarray(axes, dtype=object))
        f = result.measured_f.index.to_numpy()
        for a, name in zip(axes, cols):
            u, k = _unit(result, name)
            a.semilogy(f, k * np.abs(result.measured_f[name].to_numpy()), ".", ms=3,
                       label="measured")
            a.semilogy(f, k * np.abs(result.outputs_f[name].to_numpy()), "-", lw=1.0,
                       label="model")
            a.set_ylabel(f"|{name}| [{u}·s]" if u else f"|{name}| [s]")
        axes[0].legend(loc="best")
        axes[-1].set_xlabel("frequency [Hz]")
        if "title" in kwargs:
            fig.suptitle(kwargs["title"])
        fig.tight_layout()
    return fig
