"""Figures of the validation stage: Figs. 12 and 13 of the paper.

* :func:`plot_validation` with ``kind="prediction"`` — measured and predicted
  responses of records the model was not fitted to (Fig. 12), one column per
  record;
* ``kind="residuals"`` — the prediction residuals and their power spectra
  beside the spectra of the identification residuals (Fig. 13), one row per
  record and output.
"""

from __future__ import annotations

import numpy as np

from ._base import check_kwargs, display_unit, measured_vs_model, style, subplots

__all__ = ["plot_validation"]

def _display(result, name):
    return display_unit(result.output_units.get(name, ""))


def _label(name, unit):
    return f"{name} [{unit}]" if unit else name


def _draw_prediction(a, r, name, labels):
    """Measured and predicted ``name`` of one result on the axes ``a``, in display units."""
    u, k = _display(r, name)
    t = r.measured.index.to_numpy()
    a.plot(t, k * r.measured[name].to_numpy(), lw=0.8, label=labels[0])
    a.plot(t, k * r.predicted[name].to_numpy(), lw=1.0, ls="--", label=labels[1])
    a.set_ylabel(_label(name, u))


def _prediction(res, ax, labels):
    panels = [(r.record or r.model, r.measured, r.predicted, lambda name, r=r: _display(r, name))
              for r in res]
    return measured_vs_model(panels, ax=ax, labels=labels)


def _residuals(res, ax):
    rows = [(r, name) for r in res for name in r.residuals.columns]
    fig, axes = subplots(len(rows), 2, ax=ax, figsize=(8.0, 1.8 * len(rows) + 0.6))
    axes = np.asarray(axes, dtype=object).reshape(len(rows), 2)
    for i, (r, name) in enumerate(rows):
        u, k = _display(r, name)
        a, b = axes[i]
        t = r.residuals.index.to_numpy()
        a.plot(t, k * r.residuals[name].to_numpy(), lw=0.7)
        a.set_ylabel(_label(f"v_{name}", u))
        a.set_title(f"{r.record}: {name} prediction residual", fontsize="medium")
        f = r.psd.index.to_numpy()
        b.semilogy(f, k * k * r.psd[name].to_numpy(), lw=0.9, label="prediction")
        if r.psd_identification is not None:
            fi = r.psd_identification.index.to_numpy()
            b.semilogy(fi, k * k * r.psd_identification[name].to_numpy(), lw=0.8, ls="--",
                       label="identification record")
        if r.band_hz is not None:
            b.axvspan(*r.band_hz, color="0.9", zorder=0)
        b.set_ylabel(f"PSD [{u}²/Hz]" if u else "PSD [1/Hz]")
        if i == 0:
            b.legend(loc="upper right", fontsize="small")
        if i == len(rows) - 1:
            a.set_xlabel("time [s]")
            b.set_xlabel("frequency [Hz]")
    return fig


def _both(res, ax, labels):
    """One row per record and output: measured vs predicted | residual | PSD."""
    rows = [(r, name) for r in res for name in r.residuals.columns]
    fig, axes = subplots(len(rows), 3, ax=ax, figsize=(11.0, 1.9 * len(rows) + 0.6))
    axes = np.asarray(axes, dtype=object).reshape(len(rows), 3)
    start = 0
    for r in res:
        n = len(r.residuals.columns)
        for i, name in enumerate(r.measured.columns):
            a = axes[start + i, 0]
            _draw_prediction(a, r, name, labels)
            a.set_title(f"{r.record or r.model}: {name}", fontsize="medium")
        axes[start, 0].legend(loc="best", fontsize="small")
        _residuals([r], axes[start:start + n, 1:])
        start += n
    axes[-1, 0].set_xlabel("time [s]")
    return fig



def plot_validation(results, *, kind="prediction", ax=None, **kwargs):
    """Prediction of records the model was not fitted to (Figs. 12–13).

    Parameters
    ----------
    results : ValidationResult or list of ValidationResult
        One per predicted record (e.g. the three 1-1-2 runs).
    kind : {"prediction", "residuals", "both"}
        Measured vs predicted time histories (Fig. 12), or the prediction
        residuals with their PSD beside the identification residuals' PSD
        (Fig. 13; the identification band shaded), or both side by side
        (one row per record and output: what ``sidlib validate --plot``
        writes).
    ax : array of matplotlib Axes, optional
        Axes to draw into: (n_outputs, n_results) for ``"prediction"``,
        (n_results · n_outputs, 2) for ``"residuals"``, (n_results ·
        n_outputs, 3) for ``"both"``.
    **kwargs
        ``title`` (str); ``labels`` (pair of str; not for ``"residuals"``).

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import numpy as np, pandas as pd
    >>> from sidlib.validation import ValidationResult
    >>> t = pd.Index(np.arange(0, 2, 0.01), name="t")
    >>> z = pd.DataFrame({"q": np.sin(3 * t)}, index=t)
    >>> f = pd.DataFrame({"q": np.ones(5)}, index=pd.Index(np.arange(5.0), name="f_hz"))
    >>> m = pd.DataFrame({"rms": [0.0]}, index=pd.Index(["q"], name="output"))
    >>> none = pd.Series(dtype=float)
    >>> v = ValidationResult(none, none, pd.DataFrame(), metrics=m, measured=z, predicted=z,
    ...                      residuals=0 * z, psd=f, record="demo", output_units={"q": "rad/s"})
    >>> len(plot_validation(v).axes), len(plot_validation(v, kind="residuals").axes)
    (1, 2)
    >>> len(plot_validation(v, kind="both").axes)
    3
    """
    check_kwargs(kwargs, {"title", "labels"}, "plot_validation")
    res = list(results) if isinstance(results, (list, tuple)) else [results]
    if not res:
        raise ValueError("plot_validation: no result given")
    if kind not in ("prediction", "residuals", "both"):
        raise ValueError("plot_validation: kind must be 'prediction', 'residuals' or 'both', "
                         f"got {kind!r}")
    labels = kwargs.get("labels", ("measured", "predicted"))
    with style():
        if kind == "prediction":
            fig = _prediction(res, ax, labels)
        elif kind == "both":
            fig = _both(res, ax, labels)
        else:
            if "labels" in kwargs:
                raise TypeError("plot_validation(kind='residuals') takes no labels")
            fig = _residuals(res, ax)
        if "title" in kwargs:
            fig.suptitle(kwargs["title"])
        fig.tight_layout()
    return fig
