"""Monte Carlo statistics of a campaign table: scatter of the estimates against their errors.

Kept apart from :mod:`sidlib.campaign` (which runs the pipeline) so that the
plotting functions read campaign tables without importing the stages.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .exceptions import InputError

__all__ = ["monte_carlo_summary"]


def monte_carlo_summary(results, by=(), *, stage="estimate"):
    """Scatter of the estimates over the seeds against their reported standard errors.

    Parameters
    ----------
    results : pandas.DataFrame
        A campaign table (``results.parquet``).
    by : str or sequence of str
        Key columns defining a sweep point (e.g. ``"pulse_width_s"``); the
        seeds of one point are its Monte Carlo sample.
    stage : str or None
        Rows of this stage only (``"estimate"``; None for all).

    Returns
    -------
    pandas.DataFrame
        Indexed by ``by`` and ``parameter``; columns ``n`` (converged runs
        without error), ``truth``, ``mean``, ``bias``, ``scatter`` (sample
        standard deviation of the estimates), ``rms_error`` (about the
        truth), ``std_error`` and ``std_error_corrected`` (root mean square
        of the reported ones: an estimate's Cramér-Rao bound, a compat
        stage's coloured-residual one, see :mod:`sidlib.campaign`),
        ``ratio`` (= ``scatter / std_error``: 1 when the reported bounds are
        honest) and ``pct_rms_error``
        (= 100 rms_error / |truth|), in the parameters' own units.

    Examples
    --------
    >>> t = pd.DataFrame({"run_id": list("abcd"), "seed": [0, 1, 2, 3], "stage": "estimate",
    ...                   "parameter": "m_w", "estimate": [-1.8, -1.7, -1.9, -1.8],
    ...                   "std_error": 0.05, "std_error_corrected": 0.06, "truth": -1.8,
    ...                   "converged": True, "error": None})
    >>> s = monte_carlo_summary(t)
    >>> round(float(s.loc["m_w", "scatter"]), 4), round(float(s.loc["m_w", "ratio"]), 2)
    (0.0816, 1.63)
    """
    by = [by] if isinstance(by, str) else list(by)
    missing = [c for c in by + ["parameter", "estimate", "std_error"] if c not in results]
    if missing:
        raise InputError(f"monte_carlo_summary: the table has no column {missing[0]!r}")
    t = results[results["error"].isna() & results["converged"].astype(bool)]
    if stage is not None and "stage" in t:
        t = t[t["stage"] == stage]
    if t.empty:
        raise InputError("monte_carlo_summary: no converged run without error")

    def rms(x):
        return float(np.sqrt(np.mean(np.square(x))))

    def one(g):
        truth = g["truth"].iloc[0] if g["truth"].notna().all() else np.nan
        err = g["estimate"] - truth
        scatter = float(g["estimate"].std(ddof=1)) if len(g) > 1 else np.nan
        se = rms(g["std_error"])
        return pd.Series({
            "n": len(g), "truth": truth, "mean": g["estimate"].mean(),
            "bias": g["estimate"].mean() - truth, "scatter": scatter,
            "rms_error": rms(err), "std_error": se,
            "std_error_corrected": rms(g["std_error_corrected"]),
            "ratio": scatter / se if se > 0 else np.nan,
            "pct_rms_error": 100 * rms(err) / abs(truth) if truth else np.nan})
    order = list(dict.fromkeys(t["parameter"]))
    out = t.groupby(by + ["parameter"], sort=True)[t.columns.tolist()].apply(one)
    out["n"] = out["n"].astype(int)
    out = out.reset_index()
    out["_order"] = out["parameter"].map(order.index)
    return (out.sort_values(by + ["_order"], kind="stable").drop(columns="_order")
            .set_index(by + ["parameter"]))
