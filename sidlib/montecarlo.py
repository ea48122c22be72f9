"""Monte Carlo statistics of a campaign table: scatter of the estimates against their errors.

Kept apart from :mod:`sidlib.campaign` (which runs the pipeline) so that the
plotting functions read campaign tables without importing the stages.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .exceptions import InputError

__all__ = ["RESULT_COLUMNS", "monte_carlo_summary"]

#: A campaign table's columns that are not keys of the run (the rest are its keys).
RESULT_COLUMNS = ("run_id", "seed", "parameter", "stage", "estimate", "std_error",
                  "std_error_corrected", "truth", "converged", "error", "warnings", "wall_s")


def _one_point(t, by):
    """Refuse to pool rows of several sweep points, or of several truths, into one sample.

    A key column (not :data:`RESULT_COLUMNS`, not ``record``: records are
    realisations of one case) that varies within a ``by`` group, or a
    parameter whose truth does, mixes different cases: their spread is not
    a scatter over seeds, and the bias was taken against the first truth."""
    keys = [c for c in t.columns if c not in RESULT_COLUMNS and c not in by and c != "record"]
    groups = t.groupby(by + ["parameter"], sort=False) if by else t.groupby("parameter",
                                                                           sort=False)
    for c in keys:
        n = groups[c].nunique(dropna=False)
        if (n > 1).any():
            vals = list(dict.fromkeys(t[c].astype(str)))[:4]
            raise InputError(
                f"monte_carlo_summary: the table holds several sweep points ({c}: "
                f"{', '.join(vals)}{' ...' if t[c].nunique() > 4 else ''}); summarise by it "
                f"(by={c!r}) or select one (results[results[{c!r}] == ...])")
    spread = groups["truth"].agg(lambda x: float(x.max() - x.min()) if x.notna().all() else 0.0)
    scale = groups["truth"].agg(lambda x: float(np.abs(x).max()) if x.notna().all() else 0.0)
    bad = spread > 1e-9 * np.maximum(scale, 1e-300)
    if bad.any():
        name = bad[bad].index[0]
        name = name[-1] if isinstance(name, tuple) else name
        raise InputError(
            f"monte_carlo_summary: the rows of {name} have different truths (several records "
            "or sweep points): they are not one Monte Carlo sample; summarise by the key that "
            "sets the truth (by=...) or select one")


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
    _one_point(t, by)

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
