"""Figures of campaigns: Monte Carlo scatter against reported errors, accuracy against a key.

* :func:`plot_standard_errors` — reported Cramér–Rao (and corrected)
  standard errors against the actual scatter of the estimates over the seeds;
* :func:`plot_accuracy` — RMS error of each parameter (per cent of its
  truth) against a swept key (pulse width, band edge, input shape ...).

Each takes the campaign table (``results.parquet``, a DataFrame) and
returns the Figure.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import InputError
from ..montecarlo import monte_carlo_summary
from ._base import check_kwargs, style, subplots

__all__ = ["plot_accuracy", "plot_standard_errors"]


def _stage(results, stage, func):
    """The stage whose rows a figure summarises: ``stage``, else the table's own.

    Default: ``estimate`` when the table has it, else its only stage (a
    compatibility campaign's ``compat``).  Several stages and no
    ``estimate``, or a ``stage`` the table lacks, is an error naming the
    table's stages.
    """
    if "stage" not in results:
        return "estimate" if stage is None else stage    # no stage column: every row
    have = list(dict.fromkeys(results["stage"].dropna()))
    if stage is None:
        if "estimate" in have or not have:
            return "estimate"
        if len(have) == 1:
            return have[0]
        raise InputError(f"{func}: the table has the stages {', '.join(have)} and no "
                         f"'estimate'; give stage= one of them")
    if stage not in have:
        raise InputError(f"{func}: stage {stage!r} is not in the table (its stages: "
                         f"{', '.join(have) or 'none'})")
    return stage


def _parameters(summary, parameters):
    names = list(dict.fromkeys(summary.index.get_level_values("parameter")))
    if parameters is None:
        return names
    bad = [p for p in parameters if p not in names]
    if bad:
        raise ValueError(f"parameters: {bad[0]!r} is not in the table ({', '.join(names)})")
    return list(parameters)


def plot_standard_errors(results, *, parameters=None, stage=None, ax=None, **kwargs):
    """Reported standard errors against the Monte Carlo scatter, per parameter.

    Parameters
    ----------
    results : pandas.DataFrame
        Campaign table of one sweep point repeated over seeds.
    parameters : list of str, optional
        Parameters to show (default all of the stage).
    stage : str, optional
        The rows of this stage (``"estimate"``, ``"compat"`` ...).  Default:
        ``"estimate"`` when the table has it, else the table's only stage.
    ax : matplotlib.axes.Axes, optional
        Axes to draw into.
    **kwargs
        ``title`` (str).

    Returns
    -------
    matplotlib.figure.Figure
        Bars, per parameter and in per cent of the truth: the scatter of
        the estimates, the root-mean-square reported Cramér–Rao standard
        error and the corrected one; the ratio scatter / reported above.
    """
    check_kwargs(kwargs, {"title"}, "plot_standard_errors")
    stage = _stage(results, stage, "plot_standard_errors")
    s = monte_carlo_summary(results, stage=stage)
    names = _parameters(s, parameters)
    s = s.loc[names]
    scale = 100.0 / np.abs(s["truth"].to_numpy())
    x = np.arange(len(names))
    with style():
        fig, a = subplots(ax=ax)
        w = 0.27
        a.bar(x - w, s["scatter"] * scale, w, label="scatter of the estimates")
        # an estimate's std_error is its Cramér–Rao bound; a compat stage's is the
        # coloured-residual bound sidlib compat reports
        a.bar(x, s["std_error"] * scale, w, label="reported (Cramér–Rao)" if stage == "estimate"
              else f"reported by {stage}")
        a.bar(x + w, s["std_error_corrected"] * scale, w, label="reported, corrected")
        for xi, r, h in zip(x, s["ratio"], s["scatter"] * scale):
            a.annotate(f"×{r:.2f}", (xi - w, h), ha="center", va="bottom", fontsize=7)
        a.set_xticks(x, names)
        a.set_ylabel("standard deviation [% of truth]")
        a.set_title(kwargs.get("title", f"Monte Carlo: {int(s['n'].min())} runs per parameter"))
        a.legend()
    return fig


def plot_accuracy(results, key, *, parameters=None, stage=None, mark=None, ax=None,
                  **kwargs):
    """RMS error and reported standard error of each parameter against a swept key.

    Parameters
    ----------
    results : pandas.DataFrame
        Campaign table swept over ``key`` and repeated over seeds.
    key : str
        The swept column, numeric (a line, e.g. ``pulse_width_s`` [s],
        ``f_max_hz`` [Hz]) or not (categories, e.g. ``shape``).
    parameters : list of str, optional
        Parameters to show (default all of the stage).
    stage : str, optional
        The rows of this stage (``"estimate"``, ``"compat"`` ...).  Default:
        ``"estimate"`` when the table has it, else the table's only stage.
    mark : (float, str), optional
        A value of ``key`` to mark with a vertical line and its label (e.g.
        the pulse width of the Δt = 0.35/f_n rule [s]).
    ax : matplotlib.axes.Axes, optional
        Axes to draw into.
    **kwargs
        ``title`` (str), ``xlabel`` (str).

    Returns
    -------
    matplotlib.figure.Figure
        Solid: RMS error about the truth in per cent of it; dashed: the
        reported Cramér–Rao standard error, same scale.
    """
    check_kwargs(kwargs, {"title", "xlabel"}, "plot_accuracy")
    if key not in results:
        raise ValueError(f"key: the table has no column {key!r}")
    s = monte_carlo_summary(results, by=key, stage=_stage(results, stage, "plot_accuracy"))
    names = _parameters(s, parameters)
    values = list(dict.fromkeys(s.index.get_level_values(key)))
    numeric = all(isinstance(v, (int, float, np.number)) and not isinstance(v, bool)
                  for v in values)
    xs = np.asarray(values, dtype=float) if numeric else np.arange(len(values))
    with style():
        fig, a = subplots(ax=ax)
        for name in names:
            sub = s.xs(name, level="parameter").reindex(values)
            pct = 100.0 / np.abs(sub["truth"].to_numpy())
            line, = a.plot(xs, sub["rms_error"] * pct, "o-", label=f"{name} RMS error")
            a.plot(xs, sub["std_error"] * pct, "--", color=line.get_color(), alpha=0.7)
        if not numeric:
            a.set_xticks(xs, [str(v) for v in values])
        if mark is not None:
            a.axvline(mark[0], color="0.4", lw=0.8)
            a.annotate(mark[1], (mark[0], 1.0), xycoords=("data", "axes fraction"),
                       ha="left", va="top", fontsize=8)
        a.set_yscale("log")
        a.set_xlabel(kwargs.get("xlabel", key))
        a.set_ylabel("error [% of truth] (dashed: reported)")
        a.set_title(kwargs.get("title", f"accuracy against {key}"))
        a.legend(fontsize=7)
    return fig
