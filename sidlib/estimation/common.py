"""Data preparation and result assembly shared by the estimators.

* :class:`ParamMap` — the free-parameter vector of a
  :class:`sidlib.models.LinearModel` and its matrices, delays and Jacobians.
* :func:`as_record` — validate plain arrays ``(t, u, z)`` against a model.
* :func:`prepare_maneuver` — a :class:`sidlib.io.Maneuver` to model inputs
  (commands through the actuator model) and outputs (gyros corrected by the
  compatibility result), as perturbations about the initial trim.
* :class:`FrequencyData` and :func:`frequency_data` — a record on a
  frequency band (finite Fourier transforms of inputs and outputs).
* :func:`build_result` and :func:`frequency_result` — an
  :class:`sidlib.results.EstimationResult` from the core's fit.

The one module that every estimator (equation error, output error in the
frequency and the time domain) imports; it imports none of them.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import warnings
from dataclasses import dataclass

import numpy as np

from .. import mle, transforms
from .._cache import BoundedCache
from .._grid import SAMPLING_ATOL, SAMPLING_RTOL, first_off_step
from ..actuator import PAPER_SERVO, Servo, deflection_arrays
from ..compat import apply_compatibility
from ..exceptions import (
    ActuatorLimitWarning,
    CompatibilityWarning,
    EstimationError,
    FitWarning,
    IdentifiabilityError,
    IdentifiabilityWarning,
    ManeuverError,
    RecordWarning,
)
from ..io import REQUIRED_COLUMNS
from ..results import EstimationResult, deferred, deferred_frame, deferred_series, fit_metrics
from .._lazy import isinstance_of, lazy_module

# imported on first use: ``sidlib estimate`` never needs them (issue 12)
pd = lazy_module("pandas")

__all__ = [
    "END_TERM_SHIFT",
    "INTERSAMPLE_SHIFT",
    "MIN_R_SQUARED",
    "FrequencyData",
    "ParamMap",
    "as_record",
    "build_result",
    "check_band_energy",
    "check_excitation",
    "coloured_residuals_note",
    "corrected_maneuver",
    "eigenvalue_text",
    "end_phase",
    "end_term_shift",
    "fit_statistics",
    "frequency_data",
    "frequency_covariances",
    "frequency_result",
    "input_onset",
    "intersample_shift",
    "input_units",
    "noise_kernel",
    "not_at_rest",
    "prepare_maneuver",
    "record_digest",
    "servo_inputs",
    "start_mapping",
    "trim_mask",
    "trim_window",
    "unstable_eigenvalue",
    "warn_if_end_terms_matter",
    "warn_if_intersample_matters",
    "warn_unless_at_rest",
]

#: Coefficient of determination below which a fit warns (:class:`FitWarning`).
#: Below 0.5 the model explains less than half of an output's variation: the
#: residuals are then mostly unmodelled response, not measurement noise, so the
#: Cramér–Rao standard errors (which take the residuals for noise) are not to
#: be trusted and the estimates may describe nothing physical.  Good rig fits
#: score above 0.95 (the Hawk campaign: 0.97–0.999), a record whose responses do
#: not belong to its inputs scores below 0.3.
MIN_R_SQUARED = 0.5

#: Relative size below which a signal counts as constant, or an input's
#: in-band energy as none (rounding level of the data, not a noise threshold).
_NO_VARIANCE = 1e-10

#: Fraction of an input's energy below which it has none on the band
#: (:func:`check_band_energy`).
_NO_BAND_INPUT = 1e-3


class ParamMap:
    """Free parameters of a linear model as a vector.

    Parameters
    ----------
    model : sidlib.models.LinearModel
        The model.
    free : list of str
        Names to estimate (others are fixed at the model's nominal values).
    """

    def __init__(self, model, free):
        unknown = [k for k in free if k not in model.param_names]
        if unknown:
            raise EstimationError(f"model {model.name}: unknown parameter(s) {unknown}; "
                                  f"has {model.param_names}")
        self.model = model
        self.m = model.with_free(list(free), only=True)
        self.names = self.m.free_names
        b = self.m.bounds
        self.lower = np.array([b[k][0] for k in self.names], dtype=float)
        self.upper = np.array([b[k][1] for k in self.names], dtype=float)
        self.delay_jac = self.m.delay_jacobian()           # (n_p, n_in)
        self.delay_free = [k for k in self.names if k in set(self.m.delays.values())]
        th0 = self.m.free_values()
        # delays are parameters: tau = tau_fixed + delay_jac^T theta
        self._tau0 = self.m.delays_s(th0) - self.delay_jac.T @ th0

    def start(self, start=None):
        """Starting vector: nominal values overridden by ``start`` (a mapping or result)."""
        s = {k: float(v) for k, v in start_mapping(start).items() if k in self.m.param_names}
        return self.m.free_values(s)

    def values(self, th):
        """Full parameter dict at the free vector ``th``."""
        return self.m.values(np.asarray(th, float))

    def matrices(self, th):
        """(A, B, C, D) on SI inputs."""
        return self.m.matrices(np.asarray(th, float))

    def delays(self, th):
        """Input delays [s], shape (n_in,)."""
        return self._tau0 + self.delay_jac.T @ np.asarray(th, float)

    def jacobians(self, th):
        """(dA, dB, dC, dD), each (n_p, ...), by the free parameters."""
        return self.m.jacobians(np.asarray(th, float))

    def fixed(self):
        """Fixed parameter values (Series)."""
        return self.fixed_later().make()

    def fixed_later(self):
        """Fixed parameter values as a result field built on first read (``deferred_series``)."""
        vals = self.m.values()
        keep = [k for k in self.m.param_names if k not in self.names]
        return deferred_series([vals[k] for k in keep], keep, name="nominal")

    def fitted_model(self, th):
        """The original model with the estimates as nominal values.

        The last one is kept: a result asks for it twice (its time response
        and its ``model_object``), ~0.1 ms a copy of the model.
        """
        key = tuple(float(v) for v in th)
        if getattr(self, "_fitted", (None,))[0] != key:
            self._fitted = (key, self.model.with_values(**dict(zip(self.names, key))))
        return self._fitted[1]

    def is_affine(self, th):
        """Whether the matrices are affine in the free parameters near ``th``."""
        th = np.asarray(th, float)
        rng = np.random.default_rng(12345)
        base = self.matrices(th)
        for _ in range(2):
            d = rng.normal(size=th.size) * (1.0 + np.abs(th)) * 0.3
            d[[self.names.index(k) for k in self.delay_free]] = 0.0
            p, m = self.matrices(th + d), self.matrices(th - d)
            for M0, Mp, Mm in zip(base, p, m):
                scale = 1.0 + max(np.abs(Mp).max(), np.abs(Mm).max())
                if np.abs(Mp + Mm - 2 * M0).max() > 1e-9 * scale:
                    return False
        return True


def start_mapping(start):
    """Starting values as a dict: from None, a mapping, a Series or an EstimationResult.

    Parameters
    ----------
    start : None, mapping, pandas.Series or EstimationResult
        Starting values by parameter name (a result gives its estimates).

    Returns
    -------
    dict of str to float
    """
    if start is None:
        return {}
    if hasattr(start, "params") and hasattr(start, "std_errors"):
        start = start.params
    return {k: float(v) for k, v in dict(start).items()}


def _uniform_time(t, *, what="t"):
    t = np.asarray(t, dtype=float).ravel()
    if t.size < 8:
        raise EstimationError(f"{what}: need at least 8 samples, got {t.size}")
    dt, bad = first_off_step(t, rtol=SAMPLING_RTOL, atol=SAMPLING_ATOL)
    if bad is not None:
        raise EstimationError(
            f"{what}: sample times must be uniform and increasing: step "
            f"{t[bad + 1] - t[bad]:g} s at index {bad}, first step {dt:g} s")
    return t


def _stack(x, names, n, what):
    if isinstance_of(x, pd, "DataFrame"):
        missing = [k for k in names if k not in x.columns]
        if missing:
            raise EstimationError(f"{what}: missing column(s) {missing}")
        return x[list(names)].to_numpy(dtype=float).T
    if isinstance(x, dict):
        missing = [k for k in names if k not in x]
        if missing:
            raise EstimationError(f"{what}: missing {missing}")
        return np.array([np.asarray(x[k], float).ravel() for k in names])
    a = np.asarray(x, dtype=float)
    if a.ndim == 1:
        a = a[None, :]
    if a.shape[0] != len(names) and a.shape[1] == len(names):
        a = a.T
    if a.shape != (len(names), n):
        raise EstimationError(f"{what}: shape {a.shape}, expected ({len(names)}, {n}) "
                              f"for {list(names)}")
    return a


def as_record(t_s, u, z, model):
    """Validate and order a record for a model.

    Parameters
    ----------
    t_s : array_like, shape (N,), s
        Uniform sample times.
    u : array_like (n_inputs, N), DataFrame or dict
        Inputs (SI), by the model's input names when a DataFrame/dict.
    z : array_like (n_outputs, N), DataFrame or dict
        Measured outputs (SI), by the model's output names.
    model : LinearModel or NonlinearModel

    Returns
    -------
    t : ndarray (N,)
    U : ndarray (n_inputs, N)
    Z : ndarray (n_outputs, N)
    """
    t = _uniform_time(t_s)
    U = _stack(u, model.inputs, t.size, "u")
    Z = _stack(z, model.outputs, t.size, "z")
    if not (np.all(np.isfinite(U)) and np.all(np.isfinite(Z))):
        raise EstimationError("u and z must be finite (no NaN or Inf)")
    check_excitation(U, Z, model)
    return t, U, Z


def _constant_rows(X):
    """Which rows of ``X`` (n, N) are constant: std at most _NO_VARIANCE of the largest |x|."""
    X = np.asarray(X, dtype=float)
    return (np.std(X, axis=1) <= _NO_VARIANCE * np.abs(X).max(axis=1)).tolist()


def check_excitation(U, Z, model):
    """Refuse a record whose outputs do not vary or whose inputs do not move.

    The up-front check that every estimator runs (through :func:`as_record`):
    a constant output carries no information about any parameter (a fit to
    it "converges" to zero derivatives with zero standard errors), and a
    constant input excites nothing.

    Parameters
    ----------
    U : ndarray (n_inputs, N)
        Inputs, in the model's order.
    Z : ndarray (n_outputs, N)
        Measured outputs.
    model : LinearModel or NonlinearModel
        Gives the names.

    Raises
    ------
    IdentifiabilityError
        Naming the constant signals.
    """
    dead_out = [k for k, c in zip(model.outputs, _constant_rows(Z)) if c]
    dead_in = [k for k, c in zip(model.inputs, _constant_rows(U)) if c]
    what = []
    if dead_out:
        what.append(f"output(s) {', '.join(dead_out)} do not vary")
    if dead_in:
        what.append(f"input(s) {', '.join(dead_in)} do not move")
    if what:
        raise IdentifiabilityError(
            f"model {model.name}: {' and '.join(what)}; the record cannot identify "
            f"{', '.join(getattr(model, 'free_names', model.param_names))}",
            params=list(getattr(model, "free_names", [])))


def check_band_energy(f_hz, U, Z, u, z, dt_s, model):
    """Refuse inputs or outputs with no energy on the fitted band.

    Parameters
    ----------
    f_hz : ndarray (F,), Hz
        The band's frequencies (uniform spacing).
    U, Z : complex ndarray (n, F)
        Transforms on the band (signal unit times s).
    u, z : ndarray (n, N)
        The time-domain signals.
    dt_s : float, s
        Sample interval.
    model : LinearModel
        Gives the names.

    Raises
    ------
    IdentifiabilityError
        When an input has less than 0.1 % of its energy on the band, or an
        output less than 1e-10 (Parseval: total ``dt Σ x²``, on the band
        ``2 Δf Σ |X(f)|²``).

    Notes
    -----
    An input with under 0.1 % of its energy on the band excites the band
    only through the leakage of the finite record (a sine at 8 Hz leaks
    ~1e-4 of its energy into 0.1–3 Hz over 20 s): any fit there is a fit to
    leakage and noise.  Weakly excited records above that are judged by the
    standard errors and the fit statistics instead.
    """
    df = float(f_hz[1] - f_hz[0]) if f_hz.size > 1 else 1.0
    band = (f"{f_hz[0]:.3g}–{f_hz[-1]:.3g} Hz")
    for kind, names, X, x in (("input", model.inputs, U, u), ("output", model.outputs, Z, z)):
        # every row at once: Σ x² and Σ |X|² (X viewed as (re, im) pairs)
        x = np.asarray(x, dtype=float)
        totals = (dt_s * np.einsum("ij,ij->i", x, x)).tolist()
        Xr = np.ascontiguousarray(X, dtype=complex).view(float)
        inbands = (2.0 * df * np.einsum("ij,ij->i", Xr, Xr)).tolist()
        for k, total, inband in zip(names, totals, inbands):
            floor = _NO_BAND_INPUT if kind == "input" else _NO_VARIANCE
            if not inband > floor * total or total == 0.0:
                T = x.shape[-1] * dt_s
                coarse = ("" if df * T < 2.0 else
                          f" on the df_hz = {df:g} Hz grid, {df * T:.0f} times coarser than the "
                          f"record's resolution 1/T = {1.0 / T:.3g} Hz: a periodic input's lines "
                          f"can fall between its frequencies; try df_hz = {1.0 / T:.3g}")
                raise IdentifiabilityError(
                    f"model {model.name}: {kind} {k} has no energy on the band {band}{coarse}; "
                    "the record cannot identify the model there",
                    params=list(model.free_names))


def fit_statistics(measured, modelled, *, frequency=False):
    """Residual RMS, coefficient of determination R² and Theil's U per output.

    Parameters
    ----------
    measured, modelled : pandas.DataFrame
        One column per output (time domain, SI; or complex transforms on a
        band when ``frequency``).
    frequency : bool
        Whether the frames are transforms (then the band has no mean to
        remove and magnitudes are used).

    Returns
    -------
    dict of str to dict
        ``{output: {"rms": ..., "r_squared": ..., "theil": ...}}``; ``rms``
        in the output's SI unit (unit times s for transforms).

    Notes
    -----
    ``R² = 1 - Σ|z - y|² / Σ|z - z̄|²`` and Theil's inequality coefficient
    ``U = rms(z - y) / (rms(z) + rms(y))`` (0 perfect, 1 no skill), as in
    Klein & Morelli, *Aircraft System Identification*, Sec. 5.5 and 10,
    computed by :func:`sidlib.results.fit_metrics`.
    """
    cols = [k for k in measured.columns if k in modelled.columns]
    return _statistics(cols, measured[cols].to_numpy().T, modelled[cols].to_numpy().T,
                       frequency)


def _statistics(names, Z, Y, frequency):
    """:func:`fit_statistics` of arrays (n_outputs, N), one row per name."""
    with np.errstate(over="ignore", invalid="ignore"):   # an overflowed response: NaN R²
        m = fit_metrics(Z, Y, centre=not frequency, as_frame=False)
    return {str(k): {"rms": float(m["rms"][i]), "r_squared": float(m["r2"][i]),
                     "theil": float(m["tic"][i])} for i, k in enumerate(names)}


def _check_fit(res, stats, domain, band=None):
    """Record fit statistics in ``res.info`` and warn when R² < MIN_R_SQUARED.

    ``band``: the statistics on the band of a frequency-domain fit whose
    model is unstable (``res.info["unstable_eigenvalue"]``) and whose
    diverging (or overflowing: R² NaN) response explains little, kept as
    ``res.info["fit_band"]``; the one warning is then
    :func:`_unstable_fit_message`.
    """
    if stats is None:
        return res
    res.info["fit"] = stats
    res.info["fit_domain"] = domain
    msgs = res.info.setdefault("warnings", [])
    if band is not None:                 # an unstable model's diverging response
        res.info["fit_band"] = band
        msg = _unstable_fit_message(res, stats, band)
        msgs.append(msg)
        warnings.warn(msg, FitWarning, stacklevel=4)
        return res
    for k, st in stats.items():
        r2 = st["r_squared"]
        if np.isfinite(r2) and r2 < MIN_R_SQUARED:
            msg = (f"{res.method} fit of {res.model or 'the model'} to {res.maneuver or 'the record'}"
                   f": the model explains little of {k} (R² = {r2:.2f} < {MIN_R_SQUARED}); "
                   "the estimates and standard errors are not to be trusted"
                   + ("; equation error is biased toward zero when the outputs are this "
                      "noisy (it takes the measured states as exact); fdoe and tdoe are not"
                      if res.method == "fdee" else ""))
            msgs.append(msg)
            warnings.warn(msg, FitWarning, stacklevel=4)
    return res


def _unstable_fit_message(res, stats, band):
    """The warning for a frequency-domain fit whose model is unstable.

    Its open-loop time response diverges, so the time-domain R² is hugely
    negative whether the fit is right (an unstable aircraft flown under
    feedback: the record stays bounded while the model alone diverges) or
    wrong (a side minimum of a stable aircraft's fit, ``tests/
    test_estimation.py::test_fdee_converges_from_zero``): the message says
    so, gives the band's R² (the fit itself; below :data:`MIN_R_SQUARED`
    the estimates are not to be trusted) and names fem, because even a
    right unstable fit is biased by the turbulence the feedback carries
    into the input (``benchmarks/unstable_feedback.py``: fdoe's Za 3.3
    times its standard error in scatter under a 0.02 rad/sqrt(s) gust,
    6-7 standard errors off under 0.05, the feedback law's inverse
    under 0.1).
    """
    lam = eigenvalue_text(complex(*res.info["unstable_eigenvalue"]))
    def r2(st):
        v = st["r_squared"]
        return "overflows" if not np.isfinite(v) else f"{v:.3f}" if abs(v) < 10 else f"{v:.3g}"
    in_time = ", ".join(f"{k} {r2(st)}" for k, st in stats.items())
    on_band = ", ".join(f"{k} {r2(st)}" for k, st in band.items())
    poor = [k for k, st in band.items()
            if not (np.isfinite(st["r_squared"]) and st["r_squared"] >= MIN_R_SQUARED)]
    return (f"{res.method} fit of {res.model or 'the model'} to {res.maneuver or 'the record'}: "
            f"the fitted model is unstable (eigenvalue {lam} 1/s): its open-loop response "
            f"diverges and explains little of the record in the time domain (R² {in_time}), "
            "which says nothing of a record flown under feedback; on the band it explains "
            f"R² {on_band}"
            + (f" (below {MIN_R_SQUARED} for {', '.join(poor)}: the estimates and standard "
               "errors are not to be trusted)" if poor else "")
            + ". An unstable model is right only for an unstable aircraft flown under "
            "feedback (for a stable one this fit is wrong: start from other values), and "
            "even then turbulence, which the feedback carries into the input, biases fdoe "
            "and fdee: fit such a record with method='fem' (--method fem; hold='zoh', "
            "--hold zoh, when a digital controller holds the surface between samples)")


def unstable_eigenvalue(A):
    """The eigenvalue of ``A`` that makes it unstable (largest real part), or None.

    Unstable: a real part above 1e-6 of the largest eigenvalue's modulus
    (at least 1e-6 1/s), so a pole on the axis within rounding is not.

    Parameters
    ----------
    A : ndarray (n, n), 1/s

    Returns
    -------
    complex or None
    """
    lam = np.linalg.eigvals(A) if np.size(A) else np.zeros(0)
    if not lam.size:
        return None
    worst = lam[np.argmax(lam.real)]
    return complex(worst) if worst.real > 1e-6 * max(1.0, float(np.max(np.abs(lam)))) else None


def eigenvalue_text(lam):
    """An eigenvalue for a message: ``0.48``, or ``0.48 +- 1.2j`` for a complex pair.

    Parameters
    ----------
    lam : complex, 1/s

    Returns
    -------
    str

    Examples
    --------
    >>> eigenvalue_text(0.48), eigenvalue_text(-0.5 - 1.25j)
    ('0.48', '-0.5 +- 1.25j')
    """
    lam = complex(lam)
    return f"{lam.real:.3g}" if lam.imag == 0 else f"{lam.real:.3g} +- {abs(lam.imag):.3g}j"


def _rest_levels(t, X, *, with_ptp=False):
    """The level, noise and thresholds of each signal at the record's start.

    The reference window is the first 0.1 s (at least 5 samples, an odd
    count).  Returns
    ``(ref, move, quiet)``, each (n,): the median there, and the deviation
    from it that counts as a move (5 % of the signal's peak-to-peak, or
    five times its robust noise in the window, whichever is larger) and as
    still quiet (1 %, or three times the noise); and with ``with_ptp`` the
    peak-to-peak itself.
    """
    dt = float(t[1] - t[0])
    n0 = min(X.shape[1], max(5, int(round(0.1 / dt))))
    n0 -= 1 - n0 % 2 if n0 > 1 else 0        # odd: the median is one sample
    head = X[:, :n0]
    # np.partition, not np.median: np.median imports numpy.ma (50-60 ms of a fresh
    # ``sidlib estimate``, issue 12)
    k = n0 // 2
    ref = np.partition(head, k, axis=1)[:, k]
    noise = 1.4826 * np.partition(np.abs(head - ref[:, None]), k, axis=1)[:, k]
    ptp = X.max(axis=1) - X.min(axis=1)
    out = ref, np.maximum(0.05 * ptp, 5.0 * noise), np.maximum(0.01 * ptp, 3.0 * noise)
    return (*out, ptp) if with_ptp else out


def input_onset(t, U):
    """Index of the last quiet sample before the first input moves, or None.

    Parameters
    ----------
    t : ndarray (N,), s
        Uniform sample times.
    U : ndarray (n_inputs, N)
        Inputs (surface deflections, or commands), any units.

    Returns
    -------
    int or None
        The first input's move is the first sample that departs from the
        record's starting level by more than 5 % of its peak-to-peak (or
        five times its noise in the first 0.1 s); the onset is the last
        sample before it still within 1 % (three times the noise).  None
        when no input moves.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0, 10, 0.02)
    >>> u = np.where(t >= 1.0, np.sin(2 * np.pi * 0.5 * (t - 1.0)), 0.0)[None]
    >>> round(float(t[input_onset(t, u)]), 2)
    1.0
    """
    U = np.atleast_2d(np.asarray(U, float))
    ref, move, quiet = _rest_levels(t, U)
    dev = np.abs(U - ref[:, None])
    onset = None
    for k in range(U.shape[0]):
        moved = np.flatnonzero(dev[k] > move[k])
        if moved.size == 0:
            continue
        still = np.flatnonzero(dev[k, :moved[0]] <= quiet[k])
        i = int(still[-1]) if still.size else 0
        onset = i if onset is None else min(onset, i)
    return onset


def not_at_rest(t, U, Z):
    """Which inputs and outputs of a record are not at rest at its end.

    Parameters
    ----------
    t : ndarray (N,), s
        Uniform sample times.
    U : ndarray (n_inputs, N)
        Inputs.
    Z : ndarray (n_outputs, N)
        Outputs.

    Returns
    -------
    (list of int, list of int)
        Indices of the inputs that still move over the record's last 1 %
        (at least 5 samples): they depart from their starting level by
        more than 5 % of their peak-to-peak (or five times their noise,
        :func:`input_onset`'s rule); and of the outputs whose mean there
        is more than a quarter of their peak-to-peak off their starting
        level (a drift, such as an attitude left at a new angle).  An
        output's noise or turbulence alone does not reach a quarter.

    Notes
    -----
    The frequency-domain methods take ``x̃'(ω) = jω x̃(ω)``, true for a
    record that starts and ends at rest (the rig's: a second of trim, the
    response dead before the end).  An input still moving at the end
    leaves the states moving, and the end term ``x(T) e^{-jωT}`` the
    model leaves out biases the estimates: a 1 Hz sine to the end of a
    20 s short-period record moved ``Z_α`` by 4.5 standard errors in 30
    seeds, with ``boundary=True`` (or tdoe) unbiased.
    """
    n = min(t.size, max(5, int(round(0.01 * t.size))))
    m = U.shape[0]
    X = np.concatenate([U, Z])
    ref, move, _, ptp = _rest_levels(t, X, with_ptp=True)
    end = X[:, -n:]
    moving = np.abs(end[:m] - ref[:m, None]).max(axis=1) > move[:m]
    drift = np.abs(end[m:].mean(axis=1) - ref[m:]) > 0.25 * ptp[m:]
    if not (moving.any() or drift.any()):
        return [], []                    # the usual case, without the index lists
    return [int(i) for i in np.flatnonzero(moving)], [int(i) for i in np.flatnonzero(drift)]


def warn_unless_at_rest(data, model, method):
    """Warn (:class:`RecordWarning`) when a frequency-domain fit's record does not end at rest.

    Parameters
    ----------
    data : FrequencyData
        With its time-domain record (``t``, ``u``, ``z``); without it nothing is checked.
    model : LinearModel
        Names the inputs and outputs.
    method : str
        For the message.

    Returns
    -------
    bool
        Whether it warned.
    """
    if data.t is None or data.u is None or data.z is None or data.t.size < 10:
        return False
    moving, drift = not_at_rest(data.t, data.u, data.z)
    if not (moving or drift):
        return False
    what = ([f"input {model.inputs[i]} still moves" for i in moving]
            + [f"output {model.outputs[i]} ends away from its start" for i in drift])
    _warn_not_at_rest(f"{'; '.join(what)} over its last 1 %", method)
    return True


def _warn_not_at_rest(what, method):
    """The one warning of a record that does not end at rest, with its remedies."""
    fix = ("pass boundary=True (--boundary)" if method == "fdoe" else
           "use fdoe with boundary=True (--method fdoe --boundary)")
    warnings.warn(f"the record does not end at rest ({what}): {method} assumes it starts "
                  f"and ends at rest, and its end terms bias the estimates; {fix}, or tdoe",
                  RecordWarning, stacklevel=4)


#: The gyro and the attitude it integrates on each single-axis rig (theta' = q exactly there):
#: the columns the reader requires of that axis after its surface.
_RIG_GYRO_ATTITUDE = {axis: tuple(REQUIRED_COLUMNS[axis][1:3])
                      for axis in ("pitch", "yaw", "roll")}

#: Gyro scale error [-] against its attitude beyond which an uncompensated gyro warns.
GYRO_SCALE_LIMIT = 0.01


def gyro_scale_against_attitude(t, rate, attitude):
    """A gyro's scale error measured against the attitude it integrates, by least squares.

    Fits ``∫ rate dt = (1 + λ)(attitude − attitude₀) + b t + c`` (the
    trapezoidal integral: no noise is differentiated), the single-axis
    kinematics of the rig, and returns ``λ``.  The compatibility check
    (:mod:`sidlib.compat`) does this properly (output error, coloured-residual
    bounds); this is its one-line screen for a record fitted without it.  On
    the virtual rig's records, 20 seeds per axis: ``λ`` within 0.2 % of the
    truth (2.7, −7.2 and 12.5 %), scatter 0.2-0.4 % with error-free gyros.

    Parameters
    ----------
    t : ndarray (N,), s
    rate : ndarray (N,), rad/s
    attitude : ndarray (N,), rad

    Returns
    -------
    float
        ``λ`` [-]; NaN when the attitude does not move.
    """
    dt = float(t[1] - t[0])
    # trapezoidal integral: dt (sum_{i<=k} r_i - (r_0 + r_k) / 2)
    integral = np.cumsum(rate)
    integral -= 0.5 * (rate[0] + rate)
    integral *= dt
    # the constant eliminated by centring, then the 2x2 normal equations by hand
    # (np.linalg.lstsq's SVD cost 0.3 ms, a twentieth of an estimate)
    a = attitude - attitude.mean()
    tau = t - t.mean()
    y = integral - integral.mean()
    saa, stt, sat = float(a @ a), float(tau @ tau), float(a @ tau)
    det = saa * stt - sat * sat
    if not det > 1e-12 * saa * stt:
        return float("nan")            # the attitude does not move, or only linearly in t
    return float((float(a @ y) * stt - float(tau @ y) * sat) / det - 1.0)


def _warn_uncorrected_gyro(m, model, src):
    """Warn (:class:`CompatibilityWarning`) when a rig record's gyro disagrees with its attitude.

    Only for a single-axis rig record (sidecar ``axis`` pitch, yaw or roll,
    where the kinematics are exact), fitted without a compatibility
    correction, whose model fits the gyro: a 2.7 % scale error on the pitch
    gyro moved V_T by 11 and m_w by 8 standard errors (fdoe, the committed
    pitch 3-2-1-1; 1.3 and 0.8 after ``sidlib compat``).
    """
    pair = _RIG_GYRO_ATTITUDE.get(m.meta.get("axis"))
    if pair is None or pair[0] not in model.outputs or m.meta.get("compat"):
        return
    gyro, att = pair
    if gyro not in m.columns or att not in m.columns:
        return
    lam = gyro_scale_against_attitude(m.t, m[gyro], m[att])
    if abs(lam) > GYRO_SCALE_LIMIT:
        warnings.warn(
            f"{src}: the gyro {gyro} reads {100 * lam:+.1f} % against the rate of {att} and "
            "no compatibility correction was given: a gyro's scale error goes into the "
            "estimates (2.7 % moved V_T by 11 standard errors on the rig); run the "
            "compatibility check and pass it (compat=..., sidlib compat then --compat "
            "COMPAT.json)", CompatibilityWarning, stacklevel=4)


#: Predicted move of an estimate, in its standard errors, beyond which a
#: frequency-domain fit warns that its record does not end at rest
#: (:func:`warn_if_end_terms_matter`).  One standard error: past it the
#: reported interval no longer holds the error the end term alone makes.
#: Monte Carlo (30 seeds a case; the virtual rig's pitch and yaw 3-2-1-1 and
#: roll doublet, their input over at 3.1 s and 1.3 s, and a generic short
#: period's 3-2-1-1 over at 4.5 s, cut at 1.6-12 s), the predicted move
#: against the measured one (fdoe, or fdee, minus fdoe with ``boundary=True``
#: on the same record, over the standard error): near the threshold within
#: 0.1 (short period 6 s: 1.05 and 1.01; roll 2 s: fdoe 1.11 and 1.04, fdee
#: 1.40 and 1.51; pitch 5 s: 1.63 and 1.59; yaw 8 s: 0.71 and 0.69), up to
#: 6 within 0.9 (pitch 4 s: m_q 4.8 and 4.2; short period 4.7 s: 5.8 and
#: 5.0), larger ones over-predicted (pitch 3.5 s: 7.5 and 4.8, a linear step
#: far from the end-fitted minimum), still far past one.  The one miss: fdee
#: on the short period at 4.7 s predicts 0.97, measured 1.11.  Fully decayed
#: records (8-12 s): below 0.02 in the median.  The committed records:
#: 0.001-0.13 (0.28 on the rough rig's roll 1-1-2, which warns for ending at
#: a new angle); the rough rig with turbulence (20 seeds, all eight
#: maneuvers): at most 0.68.  ``benchmarks/end_term_montecarlo.py`` repeats it.
END_TERM_SHIFT = 1.0


def warn_if_end_terms_matter(res, method):
    """Warn (:class:`RecordWarning`) when the end term would move an estimate by a standard error.

    Reads ``res.info["end_term_shift"]`` (:func:`end_term_shift`): a record
    cut while its response still moves, with its input and its outputs'
    level back at rest, passes :func:`not_at_rest`, yet the end term biases
    fdoe and fdee.  The rig's pitch 3-2-1-1 cut at 4 s (the response still
    oscillating): fdoe's m_q 4.3 of its (inflated, 12 times the scatter)
    standard errors, 53 scatters, off (30 seeds); with ``boundary=True``
    1.0 scatter.  Warns when
    the largest move is more than :data:`END_TERM_SHIFT`.

    Parameters
    ----------
    res : sidlib.results.EstimationResult
        A fdoe (without ``boundary``) or fdee result.
    method : {"fdoe", "fdee"}
        Named in the message, with its remedy.

    Returns
    -------
    bool
        True when it warned.
    """
    worst, size = _largest_shift(res.info.get("end_term_shift"), END_TERM_SHIFT)
    if worst is None:
        return False
    _warn_not_at_rest(f"fitting its end state would move {worst} by {size:.1f} standard "
                      "errors: the response still moves at the end", method)
    return True


def _largest_shift(shift, limit):
    """``(name, |shift|)`` of the largest of ``shift`` (name -> s.e.) past ``limit``, else
    ``(None, limit)``; NaN is never larger."""
    worst, size = None, limit
    for k, v in (shift or {}).items():
        if abs(v) > size:
            worst, size = k, abs(v)
    return worst, size


def end_phase(data):
    """``e^{-jωT}`` on a record's grid, ``T`` the time of its last sample after the first.

    Parameters
    ----------
    data : FrequencyData

    Returns
    -------
    complex ndarray (n_freq,)
    """
    if data.transform is not None:
        return data.transform.end_phase
    return np.exp(-1j * data.omega_rad_s * data.duration_s)


def end_term_shift(fit, G, se):
    """How far fitting the end state would move each estimate, in its standard errors.

    The frequency-domain methods leave out the end term ``x(T) e^{-jωT}``
    of the finite Fourier transform of ``ẋ``.  One Gauss-Newton step from
    the fit's estimate with the end state ``x(T)`` added as a free nuisance
    (the residuals are linear in it) predicts what fitting it does (fdoe's
    ``boundary=True``): the part of the residuals an end term explains,
    carried over to the parameters through their covariance,

        δθ = 2 P_θ Hᵀ (Q − 2 H P_θ Hᵀ)⁻¹ g,

    with ``P_θ`` the fit's (independent-frequency) covariance, ``H = Re
    G^H S⁻¹ dv``, ``Q = Re G^H S⁻¹ G`` and ``g = Re G^H S⁻¹ v`` (the
    gradient in the parameters is zero at the estimate).

    Parameters
    ----------
    fit : sidlib.mle.MLFit
        The fit at its estimate: ``v``, ``dv``, ``s`` and ``cov`` (``(2 Re
        Σ dv^H S⁻¹ dv)⁻¹``).
    G : complex ndarray (n_end, n_out, n_freq)
        Sensitivity of the residuals to each end state.
    se : ndarray (n_p,)
        The standard errors the result reports (NaN where not positive).

    Returns
    -------
    ndarray (n_p,)
        The predicted change of each estimate (the end state fitted minus
        not) over its standard error; NaN where the standard error is NaN
        or the step is not defined (an unidentifiable parameter).
    """
    n, r, F = G.shape
    p = fit.dv.shape[2]
    Gh = np.conj(G)
    Gh *= (1.0 / fit.s)[:, None]
    Gh = Gh.reshape(n, r * F)
    H = (Gh @ fit.dv.reshape(r * F, p)).real
    Q = (Gh @ G.reshape(n, r * F).T).real
    g = (Gh @ fit.v.reshape(r * F)).real
    X = 2.0 * (fit.cov @ H.T)                    # (p, n)
    S = Q - H @ X
    if n == 2:                                   # the rig's models: no LAPACK call
        (a, b), (c, d) = S.tolist()
        g0, g1 = g.tolist()
        det = a * d - b * c
        y = np.array([d * g0 - b * g1, a * g1 - c * g0]) / det if det else np.full(2, np.nan)
    else:
        try:
            y = np.linalg.solve(S, g)
        except np.linalg.LinAlgError:
            y = np.full(n, np.nan)
    return (X @ y) / se

#: Predicted move of an estimate, in its standard errors, beyond which a
#: frequency-domain fit warns that its estimates depend on how the input went
#: between its samples (:func:`warn_if_intersample_matters`): one standard
#: error, as :data:`END_TERM_SHIFT`.  Monte Carlo (20 seeds a case; a generic
#: short period, 12 s, a 3-2-1-1 of 0.4 s pulses, its input truly linear between
#: samples or through a 0.15 s lag): the predicted move of Mde against the
#: measured one (the fit with the input read linear minus the fit, over the
#: s.e.), fdoe: 8 Hz -4.57 and -4.68 (linear input), -3.57 and -3.59 (smooth);
#: 10 Hz -4.18/-4.29, -2.87/-3.05; 20 Hz -2.01/-2.03, -1.28/-1.29; 50 Hz
#: -0.53/-0.53, -0.33/-0.33; 100 Hz -0.19, -0.12; fdee 2/3 to 3/5 of those
#: (20 Hz smooth: -0.80/-0.81); the largest single miss 0.49 at a move of 4.6.
#: Every record warns at 8-20 Hz (but fdee's at 20 Hz, smooth input) and none at
#: 50-100 Hz.  ``data/examples``: at most 0.24.  ``benchmarks/intersample_montecarlo.py``
#: repeats it.  An input through a servo is checked against the servo's course
#: (20 seeds, the short period through a servo of zeta 0.7 from a held command,
#: the truth its exact course): fdoe's Mq 1.80 s.e. off at 25 Hz and wn*dt 3,
#: 1.77 of it the reading, predicted 1.93 (miss at most 0.34; 3.18/3.12/3.43 at
#: wn*dt 4), all warn; wn*dt 2: 0.54/0.58, none; read linear instead it would
#: predict -0.41 (and -1.34 on Mde at wn*dt 0.5); the committed records (wn*dt
#: 0.22): at most 0.003.  ``benchmarks/servo_intersample_montecarlo.py``.
INTERSAMPLE_SHIFT = 1.0

#: The reading of the input between samples that the check compares with the transform's.
INTERSAMPLE_RULE = "linear"


def input_rule_change(data, known=None):
    """How the input transforms change when each input is read by the other course between samples.

    The finite Fourier transform integrates the cubic interpolant of the
    samples.  For a measured input a first-order hold (tdoe's reading) is as
    consistent with them: its change is the linear rule's
    (:meth:`sidlib.transforms.FourierTransform.rule_change`).  For an input
    that sidlib computes from a held command through a servo the course
    between samples is the servo's response: its change is that course's
    exact transform minus the cubic's
    (:meth:`sidlib.actuator.Servo.held_course_change`).  Either costs a few
    vector operations on ``data.U``.

    Parameters
    ----------
    data : FrequencyData
    known : sequence, optional
        Per input: False (or None) for a measured input; the
        :class:`~sidlib.actuator.Servo` it was computed through
        (:func:`servo_inputs`); True for an input whose course is known
        otherwise (its change is zero).

    Returns
    -------
    complex ndarray (n_inputs, n_freq) or None
        Units of the input times s; None when ``data`` has no transform or
        no time-domain input (the samples are needed), or when no input
        changes.
    """
    ft = data.transform
    if ft is None or data.u is None:
        return None
    other = ft.end_correction != INTERSAMPLE_RULE      # a measured input's other reading
    if known is None or not any(known):
        return ft.rule_change(data.U, data.u, INTERSAMPLE_RULE) if other else None
    if not any(isinstance(k, Servo) for k in known) and (all(known) or not other):
        return None
    dU = np.zeros_like(data.U)
    for i, k in enumerate(known):
        if isinstance(k, Servo):
            dU[i] = k.held_course_change(ft, data.U[i], data.u[i])
        elif not k and other:
            dU[i] = ft.rule_change(data.U[i], data.u[i], INTERSAMPLE_RULE)
    return dU


def servo_inputs(maneuver, model, servo=None):
    """The servo each model input was computed through by :func:`prepare_maneuver`, or False.

    Such an input's course between samples is the servo's response to the
    held command (``hold="zoh"``, :func:`prepare_maneuver`'s default and
    :func:`~sidlib.estimation.estimate`'s), not an assumption about the
    samples: the frequency-domain methods check the cubic reading of its
    samples against that course (:func:`input_rule_change`).

    Parameters
    ----------
    maneuver : sidlib.io.Maneuver
    model : LinearModel
    servo : as :func:`prepare_maneuver`'s

    Returns
    -------
    list of (sidlib.actuator.Servo or False)
        Per model input.
    """
    columns = maneuver.columns
    need = [k for k in model.inputs if k not in columns and f"{k}_cmd" in columns]
    # servo="none" gives no servo, a dict's None neither (_servo_of's other errors were
    # raised by prepare_maneuver already)
    if not need or isinstance(servo, str) and servo == "none":
        return [False] * len(model.inputs)
    servos = _servo_of(maneuver, servo, need)
    return [servos.get(k) or False for k in model.inputs]


def intersample_shift(fit, change, se):
    """How far reading the input by the other rule would move each estimate, in standard errors.

    One Gauss-Newton step from the fit's estimate with the residuals changed
    by ``change`` (their change under the input's other reading; the
    gradient is zero at the estimate):

        δθ = −2 P_θ Re Σ_o Σ_k ∂v_okᴴ δv_ok / s_o,

    ``P_θ = (2 Re Σ ∂vᴴ S⁻¹ ∂v)⁻¹`` the fit's covariance.

    Parameters
    ----------
    fit : sidlib.mle.MLFit
        The fit at its estimate: ``dv``, ``s`` and ``cov``.
    change : complex ndarray (n_out, n_freq)
        The change of the residuals, δv.
    se : ndarray (n_model,)
        The standard errors the result reports for the first ``n_model``
        parameters (NaN where not positive).

    Returns
    -------
    ndarray (n_model,)
        The predicted change over the standard error; NaN where it is not
        defined.
    """
    n = len(se)
    if fit.cov is None:
        return np.full(n, np.nan)
    p = fit.dv.shape[2]
    g = (np.conj(change / fit.s[:, None]).reshape(-1) @ fit.dv.reshape(-1, p)).real
    return (-2.0 * (fit.cov[:n] @ g)) / se


def warn_if_intersample_matters(res, method, dt_s, servo_inputs=None):
    """Warn (:class:`FitWarning`) when the input's reading between samples moves an estimate.

    Reads ``res.info["intersample_shift"]`` (:func:`intersample_shift`).  The
    samples of a measured input cannot tell whether it was cubic or linear
    between them; on a short period sampled at 8-10 Hz the two readings put
    ``Mde`` 3-4 standard errors apart.  An input computed through a servo
    from a held command has a known course between samples, which the cubic
    through its samples misses when the servo is fast against the sampling
    (a short period through a servo of wn·dt 3 at 25 Hz: fdoe's ``Mq`` 1.8
    standard errors off, all of it the reading).  Past
    :data:`INTERSAMPLE_SHIFT` the estimate is not supported by the data
    alone: ``res.info["intersample"]`` says so (``sidlib estimate`` prints
    it as a note) and a warning is issued.

    Parameters
    ----------
    res : sidlib.results.EstimationResult
    method : {"fdoe", "fdee"}
    dt_s : float, s
        Sample interval (named in the message).
    servo_inputs : sequence, optional
        Per input, its :class:`~sidlib.actuator.Servo` or False
        (:func:`servo_inputs`): says which message is true.

    Returns
    -------
    bool
        True when it warned.
    """
    worst, size = _largest_shift(res.info.get("intersample_shift"), INTERSAMPLE_SHIFT)
    if worst is None:
        return False
    servos = [k for k in servo_inputs or () if isinstance(k, Servo)]
    measured = not servos or not all(servo_inputs)
    if servos:
        wn = max(sv.wn_rad_s for sv in servos)
        course = (f"the cubic through the samples of an input computed through its servo "
                  f"(wn {wn:.3g} rad/s, wn*dt {wn * dt_s:.2g} at {dt_s:.3g} s: fast against "
                  "the sampling) misses the servo's course between its samples (its response "
                  "to the held command)")
    if not measured:
        msg = (f"{method}: {course}: integrating that course instead would move {worst} "
               f"by {size:.1f} standard errors, and the estimates rest on the cubic's reading; "
               "log the command and the response faster (tdoe and fem read the same samples, "
               "linear or held, not the servo's course)")
    elif servos:
        msg = (f"{method}: reading the inputs by other courses between their samples (the "
               f"measured ones linear instead of cubic, and {course}) would move {worst} by "
               f"{size:.1f} standard errors: the estimates rest on the cubic's reading, not on "
               "the data; sample the inputs faster")
    else:
        msg = (f"{method}: reading the input linear between its samples instead of cubic "
               f"would move {worst} by {size:.1f} standard errors, and the samples (every "
               f"{dt_s:.3g} s) cannot tell which it was: the estimates rest on that "
               "assumption, not on the data; sample the input faster, or fit with tdoe (which "
               "reads the input linear between samples) or fem (hold='foh' or 'zoh', --hold) "
               "when you know how it was held")
    res.info["intersample"] = msg
    warnings.warn(msg, FitWarning, stacklevel=3)
    return True


def _warn_unless_starts_at_rest(src, model, t, U, Z, trim):
    """Warn (:class:`RecordWarning`) when the trim taken as the rest level is not at rest.

    An output that drifts over the trim window by more than a fifth of its
    range (the mean of the window's last third against its first), or no
    trim at all before the input moves (under 0.1 s), means the record
    starts in motion: every signal is then taken about a level that is not
    a steady state, and every method is biased (30 seeds, a short period
    started at alpha 0.02 rad, q 0.1 rad/s: tens of scatters; tdoe with
    ``estimate_x0`` and ``detrend=False`` unbiased).
    """
    n = int(np.count_nonzero(trim))       # the trim is the record's first n samples
    dt = float(t[1] - t[0])
    what = []
    if n >= 6:
        third = n // 3
        drift = np.abs(Z[:, n - third:n].mean(axis=1) - Z[:, :third].mean(axis=1))
        ptp = Z.max(axis=1) - Z.min(axis=1)
        # a fifth: the rough rig's turbulence moves p by up to 13 % over its trim; a
        # short period released at alpha 0.02 rad, q 0.1 rad/s drifts by 34 %
        what = [f"output {model.outputs[i]} drifts by {100 * drift[i] / ptp[i]:.0f} % of its "
                "range over it" for i in np.flatnonzero(drift > 0.2 * ptp)]
    elif n * dt < 0.1 and np.any(U.max(axis=1) > U.min(axis=1)):
        what = ["the input moves from its first samples"]
    if what:
        warnings.warn(
            f"{src}: the record may not start at rest: {'; '.join(what)} (the trim "
            f"{t[0]:g}-{t[max(n, 1) - 1]:g} s is taken as the rest level): every method is "
            "then biased; give the sidecar's input.start_s after a steady trim, or fit the "
            "initial state with method='tdoe', estimate_x0=[...], detrend=False (sidlib "
            "estimate --method tdoe --estimate-x0 STATE ... --no-detrend; a prediction: "
            "validate(..., estimate_x0=True, detrend=False), sidlib validate --estimate-x0 "
            "--no-detrend)",
            RecordWarning, stacklevel=4)


def trim_mask(trim, t):
    """A ``trim=`` argument checked: a boolean mask of the record's samples.

    Parameters
    ----------
    trim : array_like of bool, shape (N,)
        The samples whose mean was subtracted from the outputs.
    t : ndarray (N,), s
        Sample times of the record.

    Returns
    -------
    ndarray of bool (N,)
        ``trim`` as an array.

    Raises
    ------
    EstimationError
        When it is not a boolean mask of the ``N`` samples.
    """
    trim = np.asarray(trim)
    if trim.shape != t.shape or trim.dtype != bool:
        raise EstimationError(f"trim must be a boolean mask of the {t.size} samples, got "
                              f"{trim.dtype} of shape {trim.shape}")
    return trim


def trim_window(maneuver, t, U=None):
    """Samples that lie before the input starts (the trim), as a boolean mask.

    Parameters
    ----------
    maneuver : sidlib.io.Maneuver or None
        Its sidecar's ``input.start_s`` [s] marks the start of the input.
    t : ndarray (N,), s
        Sample times.
    U : ndarray (n_inputs, N), optional
        The inputs.  Without ``input.start_s`` the trim is the first 5 % of
        the record, cut short at the inputs' onset (:func:`input_onset`)
        when they move before that: a trim taken while the input moves
        would shift every signal by part of its response.

    Returns
    -------
    ndarray of bool (N,)
        True for trim samples (at least two).
    """
    start = None
    inp = maneuver.meta.get("input") if maneuver is not None else None
    if isinstance(inp, dict) and inp.get("start_s") is not None:
        start = float(inp["start_s"]) - 0.1
    if start is None or start <= t[0] + 4 * (t[1] - t[0]):
        start = t[0] + max(0.05 * (t[-1] - t[0]), 5 * (t[1] - t[0]))
        if U is not None:
            onset = input_onset(t, U)
            if onset is not None:
                start = min(start, t[onset])      # the quiet samples before it
    mask = t < start
    if mask.sum() < 2:
        mask[:2] = True
    return mask


def _servo_of(m, servo, need):
    """The actuator model for the surfaces ``need``: a dict surface -> Servo or None."""
    src = m.path or m.name
    if isinstance(servo, str) and servo in ("paper", "none"):
        return {k: PAPER_SERVO if servo == "paper" else None for k in need}
    if isinstance(servo, (str, os.PathLike)):
        if not str(servo).lower().endswith(".json"):
            raise EstimationError(f"servo must be 'paper', 'none', a servo JSON file "
                                  f"(SERVO.json, from 'sidlib servo --json'), a Servo or a "
                                  f"dict of Servo, got {servo!r}")
        one = Servo.from_json(servo)
        return {k: one for k in need}
    if isinstance(servo, Servo):
        return {k: servo for k in need}
    if isinstance(servo, dict):
        missing = [k for k in need if k not in servo]
        if missing:
            raise EstimationError(f"{src}: no servo given for {', '.join(missing)}")
        return {k: servo[k] if isinstance(servo[k], Servo) or servo[k] is None
                else _servo_meta(servo[k], src) for k in need}
    if servo is not None:
        raise EstimationError(f"servo must be 'paper', 'none', a servo JSON file, a Servo or "
                              f"a dict of Servo, got {servo!r}")
    meta = m.actuator
    if not meta:
        cols = ", ".join(f"{k}_cmd" for k in need)
        raise EstimationError(
            f"{src}: the model's input(s) {', '.join(need)} must come from the command(s) "
            f"{cols}, but the sidecar gives no actuator model; add an 'actuator' entry "
            "(wn, zeta, gain, limits), log the measured deflection, or choose one: "
            "servo='paper' (--servo paper: the paper's Hawk servo, Eq. 13, for the Hawk's "
            "own records) or servo='none' "
            "(--servo none, the command is the deflection)")
    if not isinstance(meta, dict):
        raise ManeuverError("actuator must be a JSON object", file=src, column="actuator")
    if "wn" in meta or "wn_rad_s" in meta:
        one = _servo_meta(meta, src)
        return {k: one for k in need}
    missing = [k for k in need if k not in meta]
    if missing:
        raise ManeuverError(f"no actuator model for {', '.join(missing)}", file=src,
                            column="actuator")
    return {k: _servo_meta(meta[k], src) for k in need}


def _servo_meta(meta, src):
    try:
        return Servo.from_metadata(meta)
    except (ManeuverError, TypeError, AttributeError) as exc:
        raise ManeuverError(str(getattr(exc, "message", exc)), file=src,
                            column="actuator") from None


def _samples_beyond_rate(y, t, rate_limit_dps):
    """How many samples of ``np.gradient(y, t)`` exceed the rate limit.

    ``np.gradient`` on a coordinate array (~0.1 ms for 1200 samples) only
    where it can find one: each of its values is a convex combination of the
    two neighbouring slopes ``Δy/Δt`` (the one slope at the ends), so none
    exceeds their largest magnitude; when that, with a margin far above the
    formula's rounding, stays below the limit the count is 0 without it.

    Parameters
    ----------
    y : ndarray (N,), rad
        The servo's response without its limits.
    t : ndarray (N,), s
        Increasing sample times.
    rate_limit_dps : float, deg/s
        Rate limit.

    Returns
    -------
    int
    """
    dt = np.diff(t)
    slope = float(np.abs(np.diff(y) / dt).max(initial=0.0))
    margin = 1e-9 * float(np.abs(y).max(initial=0.0)) / float(dt.min(initial=np.inf))
    if np.rad2deg(slope + margin) < rate_limit_dps:
        return 0
    return int(np.sum(np.abs(np.rad2deg(np.gradient(y, t))) > rate_limit_dps))


def _warn_limits(m, servos, linear=None):
    """Warn (ActuatorLimitWarning) when commands drive a servo into its limits.

    ``linear`` (surface -> array [rad]) holds a servo's response without its
    limits when the deflections were computed already (the held command of
    :func:`sidlib.actuator.surface_deflection`); the others are simulated here
    with the command interpolated linearly.
    """
    t = m.t
    linear = linear or {}
    for k, sv in servos.items():
        if sv is None or not sv.limited:
            continue
        y = linear.get(k)
        if y is None:
            cmd = m[f"{k}_cmd"]
            y = dataclasses.replace(sv, rate_limit_dps=None,
                                    position_limit_deg=None).simulate(t, cmd)
        msgs = []
        if sv.position_limit_deg is not None:
            n = int(np.sum(np.abs(np.rad2deg(y)) > sv.position_limit_deg))
            if n:
                msgs.append(f"{n} samples beyond the position limit ±{sv.position_limit_deg:g} deg")
        if sv.rate_limit_dps is not None:
            n = _samples_beyond_rate(y, t, sv.rate_limit_dps)
            if n:
                msgs.append(f"{n} samples beyond the rate limit {sv.rate_limit_dps:g} deg/s")
        if msgs:
            warnings.warn(f"{m.path or m.name}: {k}_cmd drives the actuator into its limits: "
                          f"{' and '.join(msgs)}; the deflections are limited there "
                          "(nonlinear) and a linear fit is biased", ActuatorLimitWarning,
                          stacklevel=4)


def input_units(maneuver, model):
    """Unit of each model input in a record, as the reader converted it.

    Parameters
    ----------
    maneuver : sidlib.io.Maneuver
        The record.
    model : LinearModel or NonlinearModel
        Its ``inputs`` are looked up as :func:`prepare_maneuver` does: the
        column itself, else its command column ``<input>_cmd``.

    Returns
    -------
    dict of str to str
        ``{input: unit}`` (SI, or the unit the reader kept; ``""`` when the
        record has neither column).
    """
    units = maneuver.data_units
    return {k: units.get(_input_column(maneuver, k), "") for k in model.inputs}


def _input_column(maneuver, name):
    """The record's column of a model input: itself, else its command ``<name>_cmd``."""
    return name if name in maneuver.columns else f"{name}_cmd"


def record_digest(maneuver, model):
    """A fingerprint of the samples a model reads from a record.

    Parameters
    ----------
    maneuver : sidlib.io.Maneuver
        The record.
    model : LinearModel or NonlinearModel
        Whose inputs (their column or command column) and outputs are read.

    Returns
    -------
    str
        SHA-256 (hex) of the column names, the times and those columns'
        values as read (SI): equal for a record and a copy of it under
        another name, different when one sample differs.  A column the
        record lacks is left out.
    """
    h = hashlib.sha256()
    names = [_input_column(maneuver, k) for k in model.inputs] + list(model.outputs)
    for name, values in (("t", maneuver.t), *((c, maneuver[c]) for c in names
                                              if c in maneuver.columns)):
        h.update(name.encode() + b"\0")
        h.update(np.ascontiguousarray(values, dtype="<f8").tobytes())
    return h.hexdigest()


def corrected_maneuver(maneuver, model, compat, *, stacklevel=3):
    """The record with compat's gyro corrections applied (:func:`~sidlib.compat.apply_compatibility`).

    Its ``meta["compat"]`` holds the values applied; :func:`prepare_maneuver`
    does this for ``compat=``, and takes a record corrected already as it is.

    Parameters
    ----------
    maneuver : sidlib.io.Maneuver
    model : LinearModel or NonlinearModel
        Its gyro outputs are the ones a correction should cover.
    compat : CompatibilityResult, dict, JSON text or path
    stacklevel : int
        Of the warning.

    Returns
    -------
    sidlib.io.Maneuver

    Warns
    -----
    CompatibilityWarning
        A gyro that the model fits and the correction leaves out.
    """
    m = apply_compatibility(maneuver, compat)
    applied = m.meta.get("compat", {})
    missed = [k for k in model.outputs if k in ("p", "q", "r") and f"lambda_{k}" not in applied]
    if missed:
        done = sorted({k.split("_", 1)[1] for k in applied}) or ["no gyro"]
        warnings.warn(f"{maneuver.path or maneuver.name}: the compat correction covers "
                      f"{', '.join(done)} but not {', '.join(missed)}, which model "
                      f"{model.name} fits; {', '.join(missed)} used uncorrected",
                      CompatibilityWarning, stacklevel=stacklevel)
    return m


def prepare_maneuver(maneuver, model, *, servo=None, compat=None, detrend=True, hold="zoh"):
    """Model inputs and outputs of a maneuver, in SI, about the initial trim.

    Parameters
    ----------
    maneuver : sidlib.io.Maneuver
        The record.
    model : LinearModel or NonlinearModel
        Inputs and outputs are looked up by column name; an input that is
        absent but has a command column (``eta_cmd``) is the command passed
        through an actuator model.
    servo : {"paper", "none"}, path, sidlib.actuator.Servo, dict or None
        Actuator model for commands: None (default) uses the sidecar's
        ``actuator`` entry and refuses a command without one; ``"paper"``
        the paper's Eq. 13 servo; ``"none"`` takes the command for the
        deflection; the path of a servo JSON (``SERVO.json``, from
        ``sidlib servo --json``: :meth:`sidlib.actuator.Servo.from_json`)
        or a Servo for every surface; or a dict surface -> Servo.
    compat : CompatibilityResult, dict, JSON text or path, optional
        Gyro scale factors and biases to correct ``p, q, r`` with
        (``y = (y_m - b) / (1 + λ)``, Eq. 12).  Warns
        (:class:`~sidlib.exceptions.CompatibilityWarning`) when it does not
        correct a gyro that is a model output.
    detrend : bool
        Subtract each signal's mean over the trim before the input starts,
        so the record starts at rest (needed by the frequency-domain output
        error, whose model has no initial-condition term).
    hold : {"zoh", "linear"}
        How the logged commands behave between samples: held (default, as
        sent by a digital link and simulated by :mod:`sidlib.rig`) or
        linearly interpolated.

    Returns
    -------
    t : ndarray (N,), s
    U : ndarray (n_inputs, N), rad
    Z : ndarray (n_outputs, N), SI

    Raises
    ------
    ManeuverError
        When an input or output column is missing.
    EstimationError
        A command with no actuator model (neither sidecar nor ``servo``).

    Warns
    -----
    ActuatorLimitWarning
        Commands that drive the actuator beyond its position or rate limit
        (with the number of samples).
    CompatibilityWarning
        A compat correction that leaves a gyro output uncorrected; no compat
        correction for a rig record whose gyro reads more than
        :data:`GYRO_SCALE_LIMIT` off its attitude's rate
        (:func:`gyro_scale_against_attitude`).
    """
    m = maneuver
    src = m.path or m.name
    if compat is not None:
        m = corrected_maneuver(m, model, compat, stacklevel=4)
    else:
        _warn_uncorrected_gyro(m, model, src)      # skipped for a record corrected already
    columns = m.columns                   # arrays, not m.data: no pandas (issue 12)
    t = m.t
    inputs = []
    need = [k for k in model.inputs if k not in columns and f"{k}_cmd" in columns]
    defl = {}
    if need:
        servos = _servo_of(m, servo, need)
        through = {k: sv for k, sv in servos.items() if sv is not None}
        linear = {}
        if through:
            # the servo simulated once: the deflections and, for a held command,
            # the response without limits that the limit warning checks
            # any input's command column <input>_cmd, not only the rig's surfaces
            defl, linear = deflection_arrays(m, through, list(through), hold=hold)
        _warn_limits(m, servos, linear)
        defl.update({k: m[f"{k}_cmd"] for k, sv in servos.items() if sv is None})
    for k in model.inputs:
        if k in columns:
            inputs.append(m[k])
        elif k in defl:
            inputs.append(defl[k])
        else:
            raise ManeuverError(f"no column {k} or {k}_cmd for model input {k}",
                                file=src, column=f"{k}_cmd")
    outs = []
    for k in model.outputs:
        if k not in columns:
            raise ManeuverError(f"no column {k} for model output {k}", file=src, column=k)
        outs.append(m[k])
    U, Z = np.array(inputs), np.array(outs)
    if detrend:
        w = trim_window(m, t, U)
        _warn_unless_starts_at_rest(src, model, t, U, Z, w)
        U = U - U[:, w].mean(axis=1, keepdims=True)
        Z = Z - Z[:, w].mean(axis=1, keepdims=True)
    return t, U, Z


def build_result(fit, names, *, method, model, model_name=None, maneuver="", units=None,
                 reference=None, band_hz=None, t=None, Z=None, Y=None, f_hz=None, Zf=None,
                 Yf=None, Vf=None, output_names=None, noise_names=None, cov_corrected=None,
                 param_map=None, n_model=None, info=None, fixed=None, freq_names=None):
    """Wrap a core fit as an :class:`~sidlib.results.EstimationResult`.

    Parameters
    ----------
    fit : sidlib.mle.MLFit
        The core's fit.
    names : list of str
        Names of the fitted parameters, model parameters first.
    method : str
        Estimator name (``"fdee"``, ``"fdoe"``, ``"tdoe"`` ...).
    model : LinearModel or NonlinearModel
        The model that was fitted.
    model_name : str, optional
        Name for the result (default the model's).
    maneuver : str
        Name of the record.
    units : dict of str to str, optional
        Unit of each parameter (default the model's).
    reference : dict of str to mapping, optional
        Reference columns (truth, empirical ...), kept for fitted names.
    band_hz : (float, float), Hz, optional
        Band of a frequency-domain fit.
    t : ndarray (N,), s, optional
        Sample times of the time-domain record.
    Z, Y : ndarray (n_outputs, N), optional
        Measured and modelled outputs (SI) on ``t``.
    f_hz : ndarray (F,), Hz, optional
        Frequencies of a frequency-domain fit.
    Zf, Yf, Vf : complex ndarray (n, F), optional
        Measured, modelled and residual transforms.
    output_names : list of str, optional
        Output names (default the model's).
    noise_names : list of str, optional
        Names of the residual channels (default the outputs).
    cov_corrected : ndarray (n_p, n_p), optional
        Corrected covariance (coloured or spectral residuals).
    param_map : ParamMap, optional
        Free-parameter map of a linear model (gives the fitted model and the
        fixed values).
    n_model : int, optional
        How many of ``names`` are model parameters (default all).
    info : dict, optional
        Extra details for ``result.info``.
    fixed : pandas.Series, optional
        Values of the parameters held fixed.
    freq_names : list of str, optional
        Column names of ``Zf``/``Yf`` when they are not the outputs.

    Returns
    -------
    sidlib.results.EstimationResult
    """
    if units is None:
        mu = getattr(model, "units", {}) or {}
        units = {k: mu.get(k, "") for k in names}
    fitted = None
    n_model = len(names) if n_model is None else n_model
    if param_map is not None:
        # the model copy (~0.1 ms) on first read: sidlib estimate never reads it
        theta = np.array(fit.theta[:n_model], dtype=float)
        fitted = deferred(lambda: param_map.fitted_model(theta))
        if fixed is None:
            fixed = param_map.fixed_later()
    elif hasattr(model, "with_values"):
        try:
            fitted = model.with_values(**{k: float(v) for k, v in zip(names[:n_model],
                                                                       fit.theta[:n_model])})
        except Exception:  # noqa: BLE001 - a best-effort convenience
            fitted = None
        if fixed is None and hasattr(model, "params") and isinstance(model.params, dict):
            kept = {k: v for k, v in model.params.items() if k not in names}
            fixed = deferred_series(list(kept.values()), list(kept))
    refs = {}
    fitted_names = set(names)
    for k, v in dict(reference or {}).items():
        if v is None:
            continue
        kept = {i: float(x) for i, x in dict(v).items() if i in fitted_names}
        if kept:
            refs[k] = kept
    output_names = list(output_names or getattr(model, "outputs", []))
    noise_names = list(noise_names or output_names)
    stats = domain = None
    if t is not None and Z is not None and Y is not None:
        stats, domain = _statistics(output_names, Z, Y, False), "time"
    elif Zf is not None and Yf is not None:
        stats, domain = _statistics(freq_names or output_names, Zf, Yf, True), "band"
    band = None
    if (domain == "time" and Zf is not None and param_map is not None
            and not all(st["r_squared"] >= MIN_R_SQUARED for st in stats.values())):
        # a frequency-domain fit that explains little in the time domain: is it because its
        # model is unstable (its open-loop response diverges)?
        worst = unstable_eigenvalue(param_map.matrices(fit.theta[:n_model])[0])
        if worst is not None:
            info = {**(info or {}), "unstable_eigenvalue": [worst.real, worst.imag]}
            band = _statistics(freq_names or output_names, Zf, Yf, True)
    inf = {"information": fit.info, "unidentifiable": list(fit.unidentifiable)}
    inf.update(info or {})
    # an estimator whose corrected bound holds more than the residuals' colour says itself
    note = (inf.pop("coloured_residuals") if "coloured_residuals" in inf
            else coloured_residuals_note(fit.cov, cov_corrected, names))
    if note:
        inf["coloured_residuals"] = note
    # the model's parameters only: fem's noise intensities at 0 say "no process noise there"
    model_names = set(names[:n_model] if n_model is not None else names)
    pinned = [n for n in fit.at_bounds if n in model_names]
    if pinned:
        # the estimate is the bound, and the standard error an unconstrained one's
        inf["at_bounds"] = pinned
        which = "its bound" if len(pinned) == 1 else "their bounds"
        warnings.warn(f"{method} fit of {model_name or getattr(model, 'name', 'the model')}: "
                      f"{', '.join(pinned)} ended on {which} (a delay at 0, say): the "
                      "estimate is the bound, not a measured value, and its standard error "
                      "is not a confidence in it; fix it there (leave it out of free=) and "
                      "fit again if the bound is physical",
                      IdentifiabilityWarning, stacklevel=4)
    def frame(X, index, names, index_name):
        return None if X is None else deferred_frame(X, index, names, index_name)

    res = EstimationResult.from_arrays(
        fit.theta, fit.cov, names, converged=bool(fit.converged), iterations=int(fit.iterations),
        cost=float(fit.cost), method=method, band_hz=band_hz,
        model=model_name or getattr(model, "name", ""), maneuver=maneuver,
        units=dict(units), cost_history=tuple(float(c) for c in fit.cost_history),
        reason=fit.reason, cov_corrected=cov_corrected, reference=refs,
        fixed=deferred_series([], []) if fixed is None else fixed,
        noise=deferred_series(fit.s, noise_names[:len(fit.s)]),
        residuals=None if (t is None or Z is None or Y is None) else frame(Z - Y, t, output_names, "t"),
        outputs=None if (t is None or Y is None) else frame(Y, t, output_names, "t"),
        measured=None if (t is None or Z is None) else frame(Z, t, output_names, "t"),
        residuals_f=frame(Vf, f_hz, noise_names, "f_hz"),
        outputs_f=frame(Yf, f_hz, freq_names or output_names, "f_hz"),
        measured_f=frame(Zf, f_hz, freq_names or output_names, "f_hz"),
        model_object=fitted, info=inf)
    return _check_fit(res, stats, domain, band)


def _geometric_sum(delta, n):
    """Σ_{m=0}^{n-1} e^{-jΔm} in closed form (``n`` where Δ is a multiple of 2π)."""
    half = 0.5 * delta
    den = np.sin(half)
    small = np.abs(den) < 1e-12
    ratio = np.sin(n * half) / np.where(small, 1.0, den)
    ratio = np.where(small, n * np.cos(n * half) / np.where(small, np.cos(half), 1.0), ratio)
    return np.exp(-1j * half * (n - 1)) * ratio


def noise_kernel(f_hz, duration_s, transform=None):
    """Covariance over frequency of the finite Fourier transform of white noise.

    For white noise ``x_n`` of variance σ² the transform on the grid
    (:class:`sidlib.transforms.FourierTransform`, sample ``n`` entering
    frequency ``k`` with the weight ``dt·w_kn``) has

        E[X_k X_l*] = σ² dt² Σ_n w_kn conj(w_ln) ,
        E[X_k X_l]  = σ² dt² Σ_n w_kn w_ln ,

    a Dirichlet kernel in ``f_k − f_l`` (and ``f_k + f_l``) plus the end
    corrections.  With ``w_kn = W_k e^{-jθ_k n} + c_kn`` (``c`` nonzero on
    the first and last four samples only, :attr:`FourierTransform.
    quadrature_weights`) the sums are a closed-form geometric sum and
    8-term products, so the kernels cost O(F²), never O(N·F).

    Parameters
    ----------
    f_hz : ndarray (F,), Hz
        The grid.
    duration_s : float, s
        Record length T = N·dt.
    transform : sidlib.transforms.FourierTransform, optional
        The transform actually used (its samples, step and end-correction
        weights): the kernels are then exact.  Without it the continuous
        limit ``∫_0^T e^{-j2π(f_k − f_l)t} dt`` is used (end weights and
        sampling ignored, an error of order dt/T).

    Returns
    -------
    K : complex ndarray (F, F)
        ``E[X X^H]`` divided by its mean diagonal (so ``s·K`` is the
        covariance of residuals of mean power ``s``); Hermitian.
    L : complex ndarray (F, F)
        ``E[X Xᵀ]``, same scale; symmetric, small except where ``f_k + f_l``
        is near 0 or twice the Nyquist frequency.

    Examples
    --------
    On a grid four times finer than 1/T neighbouring frequencies are
    strongly correlated, frequencies 1/T apart not at all:

    >>> import numpy as np
    >>> K, L = noise_kernel(np.arange(0.2, 1.0, 0.02), 12.5)
    >>> np.round(np.abs(K[0, :5]), 2).tolist()
    [1.0, 0.9, 0.64, 0.3, 0.0]
    """
    f = np.asarray(f_hz, dtype=float).ravel()
    if transform is None:
        T = float(duration_s)
        dsub = f[:, None] - f[None, :]
        dsum = f[:, None] + f[None, :]
        K = np.exp(-1j * np.pi * dsub * T) * np.sinc(dsub * T)
        L = np.exp(-1j * np.pi * dsum * T) * np.sinc(dsum * T)
        return K, L
    ft = transform
    if ft.f_hz.shape != f.shape or not np.allclose(ft.f_hz, f):
        raise EstimationError("noise_kernel: the transform's grid differs from f_hz")
    n, dt = ft.n, ft.dt
    theta = ft.omega_rad_s * dt
    W, d = ft.quadrature_weights
    M = n - 1
    ends = np.array([0, 1, 2, 3, M - 3, M - 2, M - 1, M])
    c = np.concatenate([d, np.exp(-1j * theta * M)[:, None] * np.conj(d[:, ::-1])], axis=1)
    a = W[:, None] * np.exp(-1j * np.outer(theta, ends))      # interior weights there, (F, 8)
    k = np.arange(f.size)
    if f.size > 1 and ft.df_hz is not None:
        # uniform grid: the sums depend on k - l and k + l only (Toeplitz, Hankel)
        step = theta[1] - theta[0]
        j = np.arange(-(f.size - 1), f.size)
        Dsub = _geometric_sum(step * j, n)[k[:, None] - k[None, :] + f.size - 1]
        Dsum = _geometric_sum(2 * theta[0] + step * (j + f.size - 1), n)[k[:, None] + k[None, :]]
    else:
        Dsub = _geometric_sum(theta[:, None] - theta[None, :], n)
        Dsum = _geometric_sum(theta[:, None] + theta[None, :], n)
    # end terms a c^H + c a^H + c c^H = (a + c)(a + c)^H - a a^H; einsum, not BLAS:
    # (F, 8) by (8, F) products are too small for a threaded zgemm to pay
    e = a + c
    K = (np.outer(W, np.conj(W)) * Dsub + np.einsum("ki,li->kl", e, e.conj())
         - np.einsum("ki,li->kl", a, a.conj()))
    L = np.outer(W, W) * Dsum + np.einsum("ki,li->kl", e, e) - np.einsum("ki,li->kl", a, a)
    scale = float(np.mean(np.real(np.diag(K))))
    return K / scale, L / scale


_KERNELS = BoundedCache(8)


def _cached_kernel(key, f_hz, duration_s, transform):
    """noise_kernel and its number of independent frequencies, remembered for the last
    few grids (a campaign reuses one): ``(K, L, n)``."""
    def build():
        K, L = noise_kernel(f_hz, duration_s, transform)
        return K, L, float(np.real(np.trace(K)) ** 2 / np.sum(np.abs(K) ** 2))
    return _KERNELS.get(key, build)


@dataclass(frozen=True)
class FrequencyData:
    """Inputs and outputs of one record on a frequency band.

    Attributes
    ----------
    f_hz : ndarray (n_freq,), Hz
    U : complex ndarray (n_inputs, n_freq)
        Input transforms (rad·s for surfaces).
    Z : complex ndarray (n_outputs, n_freq)
        Output transforms (SI unit times s).
    duration_s : float, s
        Record length T = N·dt.
    df_hz : float, Hz
        Grid spacing.
    t, u, z : ndarray, optional
        The time-domain record (for time responses in the result).
    transform : sidlib.transforms.FourierTransform, optional
        The transform that made ``U`` and ``Z`` (gives the exact noise
        kernel, :attr:`kernel`).
    """

    f_hz: np.ndarray
    U: np.ndarray
    Z: np.ndarray
    duration_s: float
    df_hz: float
    t: np.ndarray = None
    u: np.ndarray = None
    z: np.ndarray = None
    transform: transforms.FourierTransform = None

    @property
    def kernel(self):
        """(K, L): covariance of transformed white noise on this grid, :func:`noise_kernel`.

        Computed once per grid and record length (cached, read-only arrays).
        """
        return self._kernel()[:2]

    @property
    def n_independent(self):
        """Effective number of independent frequencies of the grid, (tr K)² / ‖K‖²_F.

        Computed with :attr:`kernel`, once per grid and record length.
        """
        return self._kernel()[2]

    def _kernel(self):
        ft = self.transform
        if ft is None:
            key = (None, float(self.duration_s), self.f_hz.size, float(self.f_hz[0]),
                   float(self.f_hz[-1]), self.f_hz.tobytes())
        else:
            key = (ft.end_correction, ft.n, ft.dt, ft.f_hz.size, float(ft.f_hz[0]),
                   float(ft.f_hz[-1]), ft.f_hz.tobytes())
        return _cached_kernel(key, self.f_hz, self.duration_s, ft)

    @property
    def omega_rad_s(self):
        """Frequencies in rad/s."""
        return 2 * np.pi * self.f_hz

    @property
    def band_hz(self):
        """(lowest, highest) frequency, Hz."""
        return (float(self.f_hz[0]), float(self.f_hz[-1]))

    @property
    def info_scale(self):
        """Nominal fraction of independent frequencies, min(1, T·Δf).

        Descriptive only: the covariances use the exact :attr:`kernel`.
        """
        return float(min(1.0, self.duration_s * self.df_hz))


#: Corrected over plain standard error beyond which the plain bound is called optimistic.
COLOURED_RATIO = 1.5


def coloured_residuals_note(cov, cov_corrected, names):
    """What to say when the plain standard errors are the optimistic ones, or None.

    The plain bound takes the residuals for white measurement noise; the
    corrected one measures their colour (gusts, filtered sensors, model
    error).  On white-noise records the two agree to ~15 %; where the
    corrected is more than :data:`COLOURED_RATIO` times the plain, the plain
    is optimistic (a Monte Carlo of AR(0.9) noise and a slow gust: plain
    s.e./scatter 0.15-0.44 in tdoe, 0.37 in fdoe; corrected 0.74-1.37).  A
    note (``result.info["coloured_residuals"]``, printed by ``sidlib
    estimate``), not a warning: the rig's own tdoe fits are all in this case
    (its IMU's filtered attitudes).

    Parameters
    ----------
    cov, cov_corrected : ndarray (n_p, n_p) or None
        The plain and the corrected covariance.
    names : sequence of str
        Parameter names.

    Returns
    -------
    str or None
    """
    if cov is None or cov_corrected is None:
        return None
    with np.errstate(all="ignore"):
        p = np.sqrt(np.diagonal(np.asarray(cov, float)))
        c = np.sqrt(np.diagonal(np.asarray(cov_corrected, float)))
        ratio = np.where((p > 0) & np.isfinite(c), c / p, np.nan)
    if not np.nanmax(ratio, initial=0.0) > COLOURED_RATIO:
        return None
    worst = [i for i in np.argsort(-np.nan_to_num(ratio)) if ratio[i] > COLOURED_RATIO][:3]
    return ("the residuals are not white: std_error_corrected is "
            + ", ".join(f"{ratio[i]:.1f}x std_error for {names[i]}" for i in worst)
            + "; read std_error_corrected (std_error assumes white measurement noise)")


def frequency_data(t_s, u, z, model, *, band_hz=None, df_hz=0.02):
    """Transform a uniformly sampled record for a frequency-domain fit.

    Parameters
    ----------
    t_s : array_like (N,), s
        Uniform sample times.
    u : array_like (n_inputs, N), DataFrame or dict
        Inputs (SI), in the model's input order or by name.
    z : array_like (n_outputs, N), DataFrame or dict
        Outputs (SI).
    model : LinearModel
        Gives the input and output names.
    band_hz : (float, float), Hz, optional
        Band; default ``(2/T, 3 Hz)`` on the ``df_hz`` grid.
    df_hz : float, Hz
        Resolution (0.02 Hz in the paper).

    Returns
    -------
    FrequencyData
    """
    t, U, Z = as_record(t_s, u, z, model)
    dt = float(t[1] - t[0])
    T = t.size * dt
    if band_hz is None:
        band_hz = transforms.default_band(T, df_hz=df_hz)
    f0, f1 = (float(b) for b in band_hz)
    if not 0 < f0 < f1 <= 0.5 / dt:
        raise EstimationError(f"band_hz {band_hz} must satisfy 0 < f0 < f1 <= Nyquist "
                              f"{0.5 / dt:g} Hz")
    ft = transforms.FourierTransform(t.size, dt, band_hz=(f0, f1), df_hz=df_hz)
    XY = ft(np.vstack([U, Z]), axis=-1)
    m = U.shape[0]
    check_band_energy(ft.f_hz, XY[:m], XY[m:], U, Z, dt, model)
    return FrequencyData(ft.f_hz, XY[:m], XY[m:], T, float(df_hz), t, U, Z, ft)


def frequency_covariances(fit, data, n_model=None):
    """Covariances of a frequency-domain fit: exact for white noise, and corrected.

    Parameters
    ----------
    fit : sidlib.mle.MLFit
        A fit whose ``cov`` is the independent-frequency bound ``(2 Re Σ
        G^H S⁻¹ G)⁻¹`` (an :class:`~sidlib.mle.MLProblem` without
        ``info_scale``).
    data : FrequencyData
        The transformed record (its :attr:`~FrequencyData.kernel`).
    n_model : int, optional
        Model parameters among ``fit.theta`` (default all): the corrected
        bound needs :data:`BLOCKS_PER_PARAMETER` blocks each.

    Returns
    -------
    cov : ndarray (n_p, n_p)
        For white measurement noise: the sandwich with the residual
        covariance ``s_o K`` per output (:func:`sidlib.mle.
        kernel_residual_covariance`).  NaN where ``fit.cov`` is.
    cov_corrected : ndarray (n_p, n_p) or None
        For residuals whose spectrum is not flat and that are correlated
        between outputs and frequencies: the cluster-robust sandwich over
        blocks of two natural resolutions 1/T (at least 9 frequencies), each block's residuals
        divided by ``I − H_bb`` for the power the fit absorbed there
        (:func:`sidlib.mle.block_residual_covariance`); None when some
        parameter is unidentifiable, or when the band holds too few blocks
        (:func:`corrected_blocks_missing`).
    """
    K, L = data.kernel
    keep = [i for i in range(fit.theta.size) if np.all(np.isfinite(fit.cov[i]))]
    cov = np.full(fit.cov.shape, np.nan)
    if not keep:
        return cov, None
    # fitted residuals under-estimate the noise power by the degrees of freedom the
    # fit used: n_p of the 2 n_out F_eff real, independent observations in the band
    n_real = 2.0 * fit.v.shape[0] * data.n_independent
    dof = n_real / max(n_real - fit.theta.size, 1.0)
    ix = np.ix_(keep, keep)
    dv = fit.dv[..., keep]
    cov[ix] = dof * mle.kernel_residual_covariance(dv, fit.s, fit.cov[ix], K, complementary=L)
    if fit.unidentifiable or len(keep) < fit.theta.size:
        return cov, None
    if corrected_blocks_missing(data, fit.theta.size if n_model is None else n_model):
        return cov, None
    cov_c = mle.block_residual_covariance(fit.v, dv, fit.s, fit.cov, block=jackknife_block(data))
    return cov, cov_c


#: The corrected bound's blocks per fitted model parameter, at least.  Monte Carlo
#: (the short-period model, 5 parameters, AR(0.8) residuals, 150 seeds, 12 s records,
#: blocks of 9 frequencies): mean corrected s.e. / scatter 0.95-0.99 with 16 blocks,
#: 1.01-1.07 with 13, 1.03-1.11 with 11, 1.12-1.33 with 9, 1.3-2.2 with 6.5, 2.4-13
#: with 3 (the leverage correction of a block that holds much of the information
#: blows up).  fdoe's boundary terms do not count: with them, 16 blocks give 0.95-0.99.
BLOCKS_PER_PARAMETER = 2


def jackknife_block(data):
    """Frequencies per block of the corrected bound: two natural resolutions 1/T, at least 9.

    (Monte Carlo: with 5 frequencies, 30 s white-noise records come out 10 %
    optimistic.)
    """
    per_resolution = 1.0 / max(data.duration_s * data.df_hz, 1e-3)
    return max(int(2 * round(per_resolution)) + 1, 9)


def corrected_blocks_missing(data, n_model):
    """Why a frequency-domain fit gets no corrected bound, or None when it does.

    The block bound needs :data:`BLOCKS_PER_PARAMETER` blocks
    (:func:`jackknife_block`) per model parameter; fewer, and it is several
    times too large (no answer rather than a useless one).

    Parameters
    ----------
    data : FrequencyData
    n_model : int
        Model parameters fitted (not fdoe's boundary terms).

    Returns
    -------
    str or None
    """
    block = jackknife_block(data)
    n_blocks = data.f_hz.size // block
    need = BLOCKS_PER_PARAMETER * int(n_model)
    if n_blocks >= need:
        return None
    band = float(data.f_hz[-1] - data.f_hz[0])
    most = int(band * data.duration_s / 2.0)      # blocks of two resolutions 1/T fill the band
    how = (f"a grid of df <= {band / (9 * need):.3g} Hz gives enough" if most >= need else
           f"on a {data.duration_s:.3g} s record a {band:.3g} Hz band holds at most {most}: "
           "a longer record or a wider band")
    return (f"not given: {n_blocks} block{'s' * (n_blocks != 1)} of {block} frequencies for "
            f"{n_model} parameters, "
            f"the block bound needs {need} ({how})")


#: Grid spacing over the record's resolution (``df T``) beyond which a fit notes the loss.
COARSE_GRID = 1.5


def coarse_grid_note(data):
    """What to say when the frequency grid is much coarser than the record's resolution, or None.

    The finite Fourier transform of a ``T``-second record holds independent
    information every ``1/T``; a grid ``df`` coarser than that uses one
    frequency in ``df T``, and the standard errors grow by about
    ``sqrt(df T)``: on the 120 s example record (``data/examples``) the
    default 0.02 Hz grid gave fdoe standard errors 1.6 times those of
    ``df = 1/T`` (``df T`` = 2.4).  Noted beyond :data:`COARSE_GRID`.

    Parameters
    ----------
    data : FrequencyData

    Returns
    -------
    str or None
    """
    ratio = float(data.duration_s * data.df_hz)
    if not ratio > COARSE_GRID:
        return None
    fine = 1.0 / data.duration_s
    return (f"the df_hz = {data.df_hz:g} Hz grid is {ratio:.1f} times coarser than the "
            f"record's resolution 1/T = {fine:.3g} Hz: it uses about {100 / ratio:.0f} % of the "
            f"record's information, and its standard errors are about {math.sqrt(ratio):.1f} "
            f"times those with df_hz = {fine:.3g} (--df {fine:.3g})")


def frequency_result(fit, names, pm, data, model, *, method, name, model_name, reference,
                     time_response, n_model, noise_names=None, Zf=None, Yf=None,
                     end_terms=None, input_change=None):
    """Wrap a frequency-domain fit (fdee or fdoe) as an EstimationResult.

    Parameters
    ----------
    fit : sidlib.mle.MLFit
        The core's fit.
    names : list of str
        Names of the fitted parameters (model parameters first, then any
        nuisance parameters).
    pm : ParamMap
        The model's free-parameter map.
    data : FrequencyData
        The transformed record.
    model : sidlib.models.LinearModel
        The model.
    method : str
        ``"fdee"`` or ``"fdoe"``.
    name : str
        Record name.
    model_name : str or None
        Model name (default the model's).
    reference : dict or None
        Reference columns for ``summary()``.
    time_response : bool
        Simulate the fitted model over the record for the time-domain
        outputs and residuals.
    n_model : int
        How many of ``names`` are model parameters.
    noise_names : list of str, optional
        Names of the residual channels when they are not the outputs (the
        state equations of equation error).
    Zf, Yf : complex ndarray, optional
        Measured and modelled transforms of those channels.
    end_terms : complex ndarray (n, n_channels, n_freq), optional
        The residuals' sensitivity to the end state: with it,
        ``info["end_term_shift"]`` holds :func:`end_term_shift` per model
        parameter (in standard errors).
    input_change : complex ndarray (n_channels, n_freq), optional
        The residuals' change when the input is read linear between samples
        (:func:`input_rule_change`): with it, ``info["intersample_shift"]``
        holds :func:`intersample_shift` per model parameter.

    Returns
    -------
    sidlib.results.EstimationResult
        ``std_errors`` from the exact white-noise covariance on the grid,
        ``std_errors_corrected`` from the coloured-residual one
        (:func:`frequency_covariances`).
    """
    t = Y = Z = None
    cov, cov_c = frequency_covariances(fit, data, n_model)
    withheld = corrected_blocks_missing(data, n_model) if cov_c is None else None
    extra = {}
    if end_terms is not None:
        var = np.diagonal(cov)[:n_model]
        shift = end_term_shift(fit, end_terms, np.sqrt(np.where(var > 0, var, np.nan)))
        extra["end_term_shift"] = dict(zip(names[:n_model], shift.tolist()))
    if input_change is not None:
        var = np.diagonal(cov)[:n_model]
        shift = intersample_shift(fit, input_change, np.sqrt(np.where(var > 0, var, np.nan)))
        extra["intersample_shift"] = dict(zip(names[:n_model], shift.tolist()))
    fit = dataclasses.replace(fit, cov=cov)
    if time_response and data.t is not None:
        t, Z = data.t, data.z
        with np.errstate(over="ignore", invalid="ignore"):   # an unstable model's overflow
            Y = pm.fitted_model(fit.theta[:n_model])._modal_response(t, data.u)
    freq_names = None
    if Zf is None:
        Zf = data.Z
        Yf = data.Z - fit.v
    else:
        freq_names = noise_names
    return build_result(
        fit, names, method=method, model=model, model_name=model_name, maneuver=name,
        reference=reference, band_hz=data.band_hz, t=t, Z=Z, Y=Y, f_hz=data.f_hz,
        Zf=Zf, Yf=Yf, Vf=fit.v, output_names=list(model.outputs), noise_names=noise_names,
        param_map=pm, n_model=n_model, freq_names=freq_names, cov_corrected=cov_c,
        info={"info_scale": data.info_scale, "n_freq": int(data.f_hz.size),
              "n_freq_independent": data.n_independent,
              "duration_s": data.duration_s, "df_hz": data.df_hz,
              **({"corrected_bounds_withheld": withheld} if withheld else {}),
              **({"grid": grid} if (grid := coarse_grid_note(data)) else {}), **extra})
