"""Validation: predict a different maneuver with the identified model (Figs. 12–13).

The paper's last step (Sec. VI, Figs. 12–13): the model identified from one
maneuver predicts the response to a *different* input (a 1-1-2 on each
surface), its parameters fixed.  The prediction goes through the same path as
the estimate — actuator model, time delays, gyro corrections and removal of
the trim — so that what differs is only the input.  As in flight-test
practice, only output biases (and, optionally, initial states) are estimated
on the new record; everything the model says is held.

Metrics per output, on the prediction and side by side on the identification
record (its residuals treated the same way):

* residual RMS ``sqrt(mean(v²))`` (SI unit of the output);
* normalised RMS ``rms / (max z − min z)``;
* coefficient of determination ``R² = 1 − Σv² / Σ(z − z̄)²``;
* Theil inequality coefficient ``TIC = rms(v) / (rms(z) + rms(y))`` (0 is a
  perfect prediction, 1 no predictive value; below about 0.25–0.3 is taken
  as good agreement, Jategaonkar 2015, sec. 11.3), of ``z`` and ``y`` less
  the re-estimated output bias (a trim would make it small whatever ``v``);
* residual power spectral density (:func:`scipy.signal.welch`) and the
  fraction of residual power inside the identification band;
* the ratio of prediction to identification RMS (the paper: "of roughly the
  same magnitude").

A prediction is *flagged* when an output's RMS ratio exceeds
:data:`RMS_RATIO_LIMIT` or its R² falls below :data:`R2_LIMIT`: a model that
fits its own record but not another is not to be trusted.

References
----------
Klein, V. and Morelli, E. A., *Aircraft System Identification*, AIAA, 2006,
sec. 11.2 (model validation by prediction).  Jategaonkar, R. V., *Flight
Vehicle System Identification*, 2nd ed., AIAA, 2015, ch. 11 (model
validation, Theil's inequality coefficient).
"""

from __future__ import annotations

import os
import pathlib
import warnings
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy.integrate import trapezoid

from ._threads import single_blas_thread
from .estimation.common import (eigenvalue_text, input_units, prepare_maneuver, record_digest,
                                unstable_eigenvalue)
from .exceptions import (CompatibilityWarning, EstimationError, FitWarning, ManeuverError,
                         RecordWarning)
from .mle import colored_residual_covariance
from .results import FitResult, fit_metrics, json_number, with_fit_fields_doc

__all__ = [
    "DIVERGENCE_GROWTH",
    "R2_LIMIT",
    "RMS_RATIO_LIMIT",
    "ValidationResult",
    "fit_metrics",
    "predict",
    "residual_spectrum",
    "validate",
]

#: An output whose prediction RMS exceeds this many times its identification RMS is flagged.
RMS_RATIO_LIMIT = 2.0
#: An output whose prediction explains less than this fraction of its variance is flagged.
R2_LIMIT = 0.5

_METRICS = ("rms", "nrmse", "r2", "tic")
_JSON_METRICS = _METRICS + ("rms_identification", "rms_ratio", "power_in_band")


def residual_spectrum(v, dt_s, *, band_hz=None, segment_s=None):
    """Power spectral density of residuals and the fraction of power in a band.

    Parameters
    ----------
    v : array_like (n_outputs, N)
        Residuals.
    dt_s : float, s
        Sample interval.
    band_hz : (float, float), Hz, optional
        Band whose share of the residual power is returned (the
        identification band).
    segment_s : float, s, optional
        Welch segment length (default a quarter of the record, at least
        64 samples).

    Returns
    -------
    f_hz : ndarray (F,), Hz
    psd : ndarray (n_outputs, F)
        One-sided PSD, unit² / Hz.
    fraction : ndarray (n_outputs,)
        Power in ``band_hz`` over total power (NaN without a band).
    """
    import scipy.signal  # scipy.signal pulls in scipy.stats etc. (~0.8 s): load when used
    v = np.atleast_2d(np.asarray(v, dtype=float))
    n = v.shape[-1]
    nper = min(n, max(64, n // 4)) if segment_s is None else min(n, int(round(segment_s / dt_s)))
    f, P = scipy.signal.welch(v, fs=1.0 / dt_s, nperseg=nper, axis=-1)
    frac = np.full(v.shape[0], np.nan)
    if band_hz is not None:
        inside = (f >= band_hz[0]) & (f <= band_hz[1])
        total = trapezoid(P, f, axis=-1)
        with np.errstate(divide="ignore", invalid="ignore"):
            frac = trapezoid(np.where(inside, P, 0.0), f, axis=-1) / total
    return f, P, frac


def _model_of(result):
    model = getattr(result, "model_object", None)
    if model is None:
        raise EstimationError(
            "the result carries no model to predict with (model_object is None); validate "
            "a result returned by sidlib.estimate, or one read from a JSON file that "
            "records its model")
    return model


@single_blas_thread
def predict(model, maneuver, *, compat=None, servo=None, biases=True, estimate_x0=False,
            detrend=True):
    """Predict a maneuver's outputs with a model whose parameters are held fixed.

    Parameters
    ----------
    model : LinearModel, NonlinearModel or EstimationResult
        The identified model (a result gives its ``model_object``, the model
        with the estimates as nominal values).
    maneuver : sidlib.io.Maneuver
        The new record.
    compat : CompatibilityResult, dict or path, optional
        Gyro corrections, applied as for the estimate.
    servo : {"paper", "none"}, path, sidlib.actuator.Servo or dict, optional
        Actuator model for command columns (as for the estimate).
    biases : bool
        Estimate one output bias per output on the new record (least squares).
    estimate_x0 : bool
        Also estimate the initial state (linear models only), for records that
        do not start at rest.
    detrend : bool
        Remove the trim (the mean before the input starts), as the estimate did.

    Returns
    -------
    t : ndarray (N,), s
    Z : ndarray (n_outputs, N)
        Measured outputs, SI.
    Y : ndarray (n_outputs, N)
        Predicted outputs, SI, biases (and initial-state response) included.
    nuisance : pandas.Series
        The re-estimated biases (``bias_<output>``) and initial states
        (``x0_<state>``), SI.

    Raises
    ------
    EstimationError
        The prediction (or an initial-state response) overflows, as an
        unstable model's does over a long enough record: no metric of it is
        a number.
    """
    if hasattr(model, "params") and hasattr(model, "std_errors"):
        model = _model_of(model)
    t, U, Z = prepare_maneuver(maneuver, model, servo=servo, compat=compat, detrend=detrend)
    with np.errstate(over="ignore", invalid="ignore"):
        Y = np.asarray(model.simulate(t, U), dtype=float)
    _refuse_overflow(model, maneuver, t, Y)
    names, cols = [], []
    n_out = Y.shape[0]
    if estimate_x0:
        if not hasattr(model, "states") or not hasattr(model, "matrices"):
            raise EstimationError("estimate_x0 needs a linear model")
        zero = np.zeros_like(U)
        for i, s in enumerate(model.states):
            e = np.zeros(len(model.states))
            e[i] = 1.0
            with np.errstate(over="ignore", invalid="ignore"):
                cols.append(np.asarray(model.simulate(t, zero, x0=e), dtype=float))
            _refuse_overflow(model, maneuver, t, cols[-1], f"initial-state response x0_{s}")
            names.append(f"x0_{s}")
    if biases:
        for o in range(n_out):
            b = np.zeros((n_out, t.size))
            b[o] = 1.0
            cols.append(b)
            names.append(f"bias_{model.outputs[o]}")
    values = np.zeros(len(cols))
    if cols:
        X = np.stack([c.reshape(-1) for c in cols], axis=1)
        r = (Z - Y).reshape(-1)
        # outputs of different size and unit: weight each by its residual scale
        w = np.repeat(1.0 / np.maximum(np.std(Z - Y, axis=1), 1e-300), t.size)
        values = np.linalg.lstsq(X * w[:, None], r * w, rcond=None)[0]
        Y = Y + (X @ values).reshape(Y.shape)
    return t, Z, Y, pd.Series(values, index=names, dtype=float)


def _refuse_overflow(model, maneuver, t, Y, what="prediction"):
    """Refuse a prediction beyond floating point (its sums of squares overflow): no metric.

    Raises
    ------
    EstimationError
        Naming the record, from when, and the unstable eigenvalue if any.
    """
    # beyond this, sums of squares over the record overflow (RMS, R², covariances)
    top = np.sqrt(np.finfo(float).max / (10.0 * max(Y.shape[-1], 1)))
    with np.errstate(invalid="ignore"):
        bad = ~(np.abs(Y) < top).reshape(-1, Y.shape[-1]).all(axis=0)
    if not bad.any():
        return
    worst = _unstable_mode(model)
    raise EstimationError(
        f"{maneuver.path or maneuver.name}: the {what} of model "
        f"{getattr(model, 'name', '') or ''} overflows (from t = {t[np.argmax(bad)]:.4g} s"
        + (f"; the model is unstable, eigenvalue {eigenvalue_text(worst)} 1/s" if worst else "")
        + "): there is nothing to compare with the record")


@with_fit_fields_doc
@dataclass(frozen=True, eq=False, repr=False)
class ValidationResult(FitResult):
    """Prediction of a record by an identified model, and how well it did.

    A :class:`~sidlib.results.FitResult` whose parameters are what was
    re-estimated on the new record (output biases ``bias_<output>``, initial
    states ``x0_<state>``; SI), with coloured-residual standard errors; the
    model's own parameters are held.  :meth:`summary` is the metrics table.

    Parameters
    ----------
    metrics : pandas.DataFrame
        Index ``output``; columns ``rms``, ``nrmse``, ``r2``, ``tic``,
        ``power_in_band`` (prediction), the same with suffix
        ``_identification`` (the identification record), and ``rms_ratio``.
    measured, predicted, residuals : pandas.DataFrame
        Time series of the new record, index ``t`` [s], one column per output
        (SI).
    psd : pandas.DataFrame
        Residual PSD of the prediction, index ``f_hz``, one column per output.
    psd_identification : pandas.DataFrame or None
        Residual PSD of the identification record.
    model : str
        Name of the model.
    record : str
        Name of the predicted record.
    identification_record : str
        Name of the record the model was identified from.
    output_units : dict of str to str
        SI unit of each output.
    estimated : tuple of str
        What was re-estimated on the new record (``"output biases"``,
        ``"initial states"``); the model parameters never are.
    warnings : tuple of str
        What makes the metrics no prediction (the record is the one the
        model was identified from) or no validation (the estimate did not
        converge, or warned when it was fitted; the model is unstable and
        its prediction diverges).
    """

    metrics: pd.DataFrame = None
    measured: pd.DataFrame = None
    predicted: pd.DataFrame = None
    residuals: pd.DataFrame = None
    psd: pd.DataFrame = None
    psd_identification: pd.DataFrame | None = None
    model: str = ""
    record: str = ""
    identification_record: str = ""
    output_units: dict = field(default_factory=dict)
    estimated: tuple = ()
    warnings: tuple = ()

    @property
    def biases(self):
        """The re-estimated output biases and initial states, SI (pandas.Series)."""
        return self.params

    @property
    def flagged(self):
        """Outputs the prediction does not support, with the reason.

        Returns
        -------
        dict of str to str
            ``{output: reason}`` for each output whose RMS ratio exceeds
            :data:`RMS_RATIO_LIMIT` or whose R² is below :data:`R2_LIMIT`.
        """
        out = {}
        for o, row in self.metrics.iterrows():
            why = []
            if np.isfinite(row["rms_ratio"]) and row["rms_ratio"] > RMS_RATIO_LIMIT:
                why.append(f"prediction RMS {row['rms_ratio']:.3g} times the identification RMS "
                           f"(limit {RMS_RATIO_LIMIT:g})")
            if np.isfinite(row["r2"]) and row["r2"] < R2_LIMIT:
                why.append(f"R² {row['r2']:.3g} below {R2_LIMIT:g}")
            if why:
                out[o] = "; ".join(why)
        return out

    def summary(self, reference=None):
        """The metrics table, one row per output.

        Parameters
        ----------
        reference : None
            Not used (a validation has no reference values); kept so that
            every result's ``summary()`` is called alike.

        Returns
        -------
        pandas.DataFrame
            Index ``output``: ``unit``, prediction and identification RMS,
            their ratio, normalised RMS, R², TIC and the share of residual
            power in the identification band.
        """
        m = self.metrics
        df = pd.DataFrame({
            "unit": pd.Series(self.output_units, dtype=object).reindex(m.index),
            "rms": m["rms"], "rms_identification": m["rms_identification"],
            "rms_ratio": m["rms_ratio"], "nrmse": m["nrmse"], "r2": m["r2"],
            "r2_identification": m["r2_identification"], "tic": m["tic"],
            "tic_identification": m["tic_identification"],
            "power_in_band": m["power_in_band"],
        })
        df.index.name = "output"
        return df

    def _extra_dict(self):
        outs = {}
        for o, row in self.metrics.iterrows():
            outs[o] = {k: json_number(row[k]) for k in _JSON_METRICS}
            outs[o]["unit"] = self.output_units.get(o, "")
        return {
            "model": self.model, "record": self.record,
            "identification_record": self.identification_record,
            "outputs": outs,
            "biases": {k: {"estimate": json_number(v),
                           "std_error": json_number(self.std_errors.get(k))}
                       for k, v in self.params.items()},
            "estimated": list(self.estimated),
            "flagged": self.flagged,
            "warnings": list(self.warnings),
        }

    @classmethod
    def _extra_kwargs(cls, d):
        outs = d.get("outputs") or {}
        metrics = pd.DataFrame({o: {k: (np.nan if v.get(k) is None else float(v[k]))
                                    for k in _JSON_METRICS} for o, v in outs.items()}).T
        metrics.index.name = "output"
        for k in _METRICS:
            if f"{k}_identification" not in metrics:
                metrics[f"{k}_identification"] = np.nan
        return dict(metrics=metrics, model=str(d.get("model", "")),
                    record=str(d.get("record", "")),
                    identification_record=str(d.get("identification_record", "")),
                    output_units={o: str(v.get("unit", "")) for o, v in outs.items()},
                    estimated=tuple(d.get("estimated", ())),
                    warnings=tuple(str(w) for w in d.get("warnings") or ()))

    def plot(self, **kwargs):
        """Measured vs predicted responses and the residual spectra (Figs. 12–13).

        Parameters
        ----------
        **kwargs
            Passed to :func:`sidlib.plotting.plot_validation`.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from .plotting.validation import plot_validation  # matplotlib: loaded only to plot
        return plot_validation(self, **kwargs)

    def __repr__(self):
        flagged = self.flagged
        return (f"<ValidationResult: {self.model or 'model'} predicting {self.record or 'record'}, "
                f"{len(self.metrics)} outputs, "
                + (f"flagged: {', '.join(flagged)}" if flagged else "nothing flagged")
                + " (see .summary())>")

    def _repr_html_(self):
        return (f"<p>{self.model or 'model'} predicting {self.record or 'record'}</p>"
                + self.summary().to_html(float_format=lambda v: f"{v:.4g}"))


def _identification_metrics(result, outputs, biases):
    """Metrics and residuals of the identification record, biases removed the same way.

    From the result's time series, or (a result read from JSON) from its
    ``fit`` document; NaN for what neither gives.
    """
    nan = pd.DataFrame(np.nan, index=pd.Index(outputs, name="output"), columns=list(_METRICS))
    if not hasattr(result, "identification_metrics"):
        return nan, None, None
    m = result.identification_metrics(biases=biases).reindex(outputs)
    v = result.identification_residuals(biases=biases)
    if v is None or not set(outputs) <= set(v.columns):
        return m, None, None
    t = v.index.to_numpy()
    return m, v[outputs].to_numpy().T, float(t[1] - t[0])


@single_blas_thread
def validate(result, maneuver, *, compat=None, servo=None, biases=True, estimate_x0=False,
             detrend=True):
    """Predict a record with an identified model and compare with its identification.

    Parameters
    ----------
    result : EstimationResult
        The estimate (from :func:`sidlib.estimate`, or read back with
        ``EstimationResult.from_json``); its model, with the estimates as
        values, makes the prediction.
    maneuver : sidlib.io.Maneuver
        The record to predict (e.g. a 1-1-2 run).
    compat : CompatibilityResult, dict or path, optional
        Gyro corrections for the new record (as for the estimate).
    servo : {"paper", "none"}, path, sidlib.actuator.Servo or dict, optional
        Actuator model for command columns.
    biases : bool
        Re-estimate one bias per output on the new record.
    estimate_x0 : bool
        Also re-estimate the initial state (linear models).
    detrend : bool
        Remove the trim as the estimate did.

    Returns
    -------
    ValidationResult

    Warns
    -----
    RecordWarning
        The record is the one the model was identified from (the same file
        or the same samples): the metrics are no prediction (also in the
        result's ``warnings``).
    FitWarning
        The estimate did not converge or warned when it was fitted (its
        ``info["warnings"]``, kept in its JSON): good metrics do not validate
        it (also in the result's ``warnings``).  Or the model is unstable
        and grows more than :data:`DIVERGENCE_GROWTH` times over the record:
        its open-loop prediction diverges, and the metrics measure that.
    CompatibilityWarning
        The estimate corrected a gyro of the model's outputs (its
        ``info["compat"]``) and ``compat`` is None: the record is predicted
        uncorrected (also in the result's ``warnings``).

    Raises
    ------
    ManeuverError
        The record lacks a column the model needs, or an input or output is
        in another unit than on the identification record (naming both).
    EstimationError
        The result carries no model, or its prediction overflows (see
        :func:`predict`).

    Examples
    --------
    Identify the pitch model from the campaign's 3-2-1-1 and predict its 1-1-2:

    >>> import sidlib as sid
    >>> ident = sid.datasets.load_maneuver("hawk", "pitch_3211")
    >>> other = sid.datasets.load_maneuver("hawk", "pitch_112")
    >>> gyro = {k: ident.truth[k] for k in ("lambda_q", "b_q")}
    >>> r = sid.estimate(ident, "pitch", compat=gyro)
    >>> v = validate(r, other, compat=gyro)
    >>> bool((v.metrics["rms_ratio"] < 2).all()), v.flagged
    (True, {})
    """
    model = _model_of(result)
    _check_units(result, model, maneuver)
    own = _own_record(result, model, maneuver)
    if own:
        warnings.warn(own, RecordWarning, stacklevel=2)
    unfit = _unsupported_estimate(result)
    if unfit:
        warnings.warn(unfit, FitWarning, stacklevel=2)
    uncorrected = None if compat is not None else _uncorrected_gyros(result, model, maneuver)
    if uncorrected:
        warnings.warn(uncorrected, CompatibilityWarning, stacklevel=2)
    t, Z, Y, nuis = predict(model, maneuver, compat=compat, servo=servo, biases=biases,
                            estimate_x0=estimate_x0, detrend=detrend)
    diverges = _diverging_prediction(model, maneuver, float(t[-1] - t[0]))
    if diverges:
        warnings.warn(diverges, FitWarning, stacklevel=2)
    outputs = list(model.outputs)
    dt = float(t[1] - t[0])
    band = getattr(result, "band_hz", None)
    V = Z - Y
    # about the trim the biases re-estimate: Theil's coefficient (rms(z) + rms(y)
    # below) is not offset-free, and a record's trim is no prediction
    trim = np.array([nuis.get(f"bias_{o}", 0.0) for o in outputs])[:, None]
    pred = fit_metrics(Z - trim, Y - trim)
    f, P, frac = residual_spectrum(V, dt, band_hz=band)
    ident, V_id, dt_id = _identification_metrics(result, outputs, biases)
    psd_id = None
    frac_id = np.full(len(outputs), np.nan)
    if V_id is not None:
        f_id, P_id, frac_id = residual_spectrum(V_id, dt_id, band_hz=band)
        psd_id = pd.DataFrame(P_id.T, index=pd.Index(f_id, name="f_hz"), columns=outputs)
    metrics = pred.copy()
    metrics["power_in_band"] = frac
    for k in _METRICS:
        metrics[f"{k}_identification"] = ident[k].to_numpy()
    metrics["power_in_band_identification"] = frac_id
    with np.errstate(divide="ignore", invalid="ignore"):
        metrics["rms_ratio"] = metrics["rms"] / metrics["rms_identification"]
    metrics.index = pd.Index(outputs, name="output")
    # standard errors of the nuisance values: the residuals are coloured, so the
    # plain least-squares bound would be optimistic (Morelli & Klein 1997)
    se = pd.Series(np.nan, index=nuis.index, dtype=float)
    if len(nuis):
        s = np.maximum(np.var(V, axis=1), 1e-300)
        dv = np.zeros((len(outputs), t.size, len(nuis)))
        for j, name in enumerate(nuis.index):
            if name.startswith("bias_"):
                dv[outputs.index(name[5:]), :, j] = -1.0
        if np.all(dv.any(axis=(0, 1))):
            M = np.einsum("onp,onq->pq", dv / s[:, None, None], dv)
            cov = colored_residual_covariance(V, dv, s, np.linalg.inv(M))
            se[:] = np.sqrt(np.clip(np.diag(cov), 0, None))
    idx = pd.Index(t, name="t")
    estimated = tuple(x for x, on in (("output biases", biases), ("initial states", estimate_x0))
                      if on)
    units = {o: _si_unit(o, maneuver) for o in outputs}
    cov = pd.DataFrame(np.diag(se.to_numpy() ** 2), index=nuis.index, columns=nuis.index)
    return ValidationResult(
        params=nuis, std_errors=se, cov=cov, method="validation",
        band_hz=None if band is None else tuple(float(b) for b in band),
        units={k: units.get(k.split("_", 1)[1], "") for k in nuis.index},
        metrics=metrics,
        measured=pd.DataFrame(Z.T, index=idx, columns=outputs),
        predicted=pd.DataFrame(Y.T, index=idx, columns=outputs),
        residuals=pd.DataFrame(V.T, index=idx, columns=outputs),
        psd=pd.DataFrame(P.T, index=pd.Index(f, name="f_hz"), columns=outputs),
        psd_identification=psd_id,
        model=getattr(result, "model", "") or getattr(model, "name", ""),
        record=getattr(maneuver, "name", ""),
        identification_record=getattr(result, "maneuver", ""), output_units=units,
        estimated=estimated,
        warnings=tuple(w for w in (own, unfit, uncorrected, diverges) if w))


def _check_units(result, model, maneuver):
    """Refuse a record whose inputs or outputs are in other units than the identification's.

    The units compared are those the reader converted to (a record in deg
    and one in rad agree, one in cm does not).  A result that records no
    input units (an estimate JSON of an older version) has its outputs
    compared only; a unit either side does not know (``""``) is not compared.
    """
    info = getattr(result, "info", None) or {}
    ident = getattr(result, "maneuver", "") or info.get("record") or "the identification record"
    have = {"input": input_units(maneuver, model),
            "output": {o: _si_unit(o, maneuver) for o in model.outputs}}
    for kind in ("input", "output"):
        for name, was in (info.get(f"{kind}_units") or {}).items():
            now = have[kind].get(name, "")
            if was and now and now != was:
                column = name if name in maneuver.columns else f"{name}_cmd"
                raise ManeuverError(
                    f"model {kind} {name} is in {now}, but in {was} on the record the model was "
                    f"identified from ({ident}): its derivatives do not apply; convert the "
                    "column or correct the sidecar's units", file=maneuver.path or maneuver.name,
                    column=column)


def _own_record(result, model, maneuver):
    """Why ``maneuver`` is the identification record itself, or None.

    The same file (the result's ``record_file`` resolved from the working
    folder, through links), or the same samples: the record's
    :func:`~sidlib.estimation.common.record_digest` equals the one the
    estimate stored, so a copy under another name is caught too.  A result
    that stores neither (an older JSON, a result built by hand) is not
    checked.
    """
    info = getattr(result, "info", None) or {}
    where = maneuver.path or maneuver.name
    ident = getattr(result, "maneuver", "") or info.get("record") or "?"
    fitted, path = info.get("record"), maneuver.path
    same = (fitted and path is not None and pathlib.Path(fitted).is_file()
            and pathlib.Path(path).is_file() and os.path.samefile(fitted, path))
    if not same and info.get("record_digest"):
        same = record_digest(maneuver, model) == info["record_digest"]
        if same:
            ident += ", the same samples"
    if not same:
        return None
    return (f"{where}: the record the model was identified from ({ident}): its metrics are "
            "the fit's, not a prediction; validate on another record")


def _unsupported_estimate(result):
    """Why the estimate is no identified model to validate, or None.

    A fit that did not converge, or one that warned when it was made (the
    messages ``info["warnings"]`` keeps, also in an estimate JSON: a model
    that explains little of its record, a record not at rest at its start or
    end ...): a prediction that matches a record, or an RMS no worse than
    that of such a fit, does not make its model a trusted one.
    """
    info = getattr(result, "info", None) or {}
    said = [str(w).splitlines()[0] for w in info.get("warnings") or () if str(w)]
    why = []
    if getattr(result, "converged", True) is False:
        reason = str(getattr(result, "reason", "") or "").strip()
        why.append("did not converge" + (f" ({reason})" if reason else ""))
    if said:
        why.append(f"warned when fitted ({len(said)} warning{'s' if len(said) > 1 else ''}, "
                   f"the first: {said[0].rstrip('.')})")
    if not why:
        return None
    ident = getattr(result, "maneuver", "") or info.get("record") or "its record"
    return (f"the estimate of {getattr(result, 'model', '') or 'the model'} on {ident} "
            f"{' and '.join(why)}: metrics that look good do not validate an estimate its "
            "own record does not support (see the fit's warnings)")


def _uncorrected_gyros(result, model, maneuver):
    """Why a record predicted without gyro corrections is not the estimate's case, or None.

    The estimate corrected a gyro its model fits (``info["compat"]``, kept
    in its JSON); predicted raw, the record's scale error and bias count as
    the model's error.  Only called when the validation is given no
    corrections (a correction given that leaves the gyro out warns in
    :func:`~sidlib.estimation.common.prepare_maneuver`).
    """
    used = (getattr(result, "info", None) or {}).get("compat") or {}
    gyros = [o for o in model.outputs if f"lambda_{o}" in used or f"b_{o}" in used]
    if not gyros:
        return None
    values = ", ".join(f"{k} {used[k]:.4g}" for g in gyros for k in (f"lambda_{g}", f"b_{g}")
                       if k in used)
    return (f"{maneuver.path or maneuver.name}: the estimate corrected gyro "
            f"{', '.join(gyros)} ({values}; b in rad/s), but the record is predicted with "
            f"{', '.join(gyros)} uncorrected: its gyro's scale error and bias count as the "
            "model's error; pass the record's corrections (--compat COMPAT.json, compat=...)")


#: Growth over the record of an unstable model's open-loop response above which its
#: prediction is said to diverge (the metrics then measure the divergence).
DIVERGENCE_GROWTH = 10.0


def _unstable_mode(model):
    """The eigenvalue [1/s] that makes a state-space model unstable, or None (stable, or no A)."""
    try:
        return unstable_eigenvalue(model.matrices()[0])
    except (AttributeError, TypeError, ValueError):   # not a state-space model
        return None


def _diverging_prediction(model, maneuver, duration_s):
    """Why the open-loop prediction of an unstable model says nothing of it, or None.

    A linear model with an eigenvalue of positive real part ``s`` grows by
    ``exp(s T)`` over a record of ``T`` s: above :data:`DIVERGENCE_GROWTH`
    any error in its start or input (the measured input of an aircraft flown
    under feedback, noise) swamps the prediction, however right the model.
    A mode that grows less over the record (a slow spiral) is no reason.
    """
    worst = _unstable_mode(model)
    if worst is None or worst.real * duration_s <= np.log(DIVERGENCE_GROWTH):
        return None
    return (f"model {getattr(model, 'name', '') or ''} is unstable (eigenvalue "
            f"{eigenvalue_text(worst)} 1/s): its "
            f"open-loop response grows by {np.exp(min(worst.real * duration_s, 700)):.3g} times "
            f"over the {duration_s:.3g} s of {maneuver.path or maneuver.name}, so the prediction "
            "diverges whatever the model's accuracy and its metrics (and flags) measure the "
            "divergence, not the model")


def _si_unit(column, maneuver):
    """Unit the reader converted a column to (SI, or the unit it kept)."""
    return getattr(maneuver, "data_units", {}).get(column, "")
