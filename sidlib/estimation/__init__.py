"""Parameter estimation: equation error and output error, frequency and time domain.

One maximum-likelihood core (:mod:`sidlib.mle`, modified Newton–Raphson
with Levenberg–Marquardt safeguarding for the cost of Eq. 17, S_vv from
Eq. 21) is shared by three methods, one module each:

fdee      frequency-domain equation error with per-input delays (Eqs. 18–19),
          module :mod:`.equation_error`
fdoe      frequency-domain output error with per-input delays (Eqs. 14–17,
          20–23), module :mod:`.output_error`
tdoe      time-domain output error for linear and user-written nonlinear
          models, module :mod:`.time_domain`
fem       time-domain filter error: output error with a steady-state Kalman
          filter for process noise (turbulence), linear models, stable or
          not, module :mod:`.filter_error`
estimate  the front end: a maneuver (or plain arrays) and a model in, an
          :class:`~sidlib.results.EstimationResult` out
estimate_file  the same from a maneuver file (the ``sidlib estimate`` command)

Data preparation and result assembly shared by the three live in
:mod:`.common`.  The import graph inside the package runs one way:
``common`` <- ``equation_error`` <- ``output_error``, ``common`` <- ``time_domain``,
and this front end imports them all.

Examples
--------
Fit the constrained pitch model (Eq. 2) to a simulated rig maneuver, equation
error from zero and output error from there, as in the paper:

>>> import sidlib as sid
>>> m = sid.rig.simulate_maneuver("pitch", "3-2-1-1", seed=0)
>>> r = sid.estimation.estimate(m, "pitch", method="fdoe",
...                             compat={k: m.truth[k] for k in ("lambda_q", "b_q")})
>>> r.converged, r.band_hz
(True, (0.18, 3.0))
>>> list(r.summary().columns)
['estimate', 'std_error', 'pct_error', 'std_error_corrected', 'unit', 'truth', 'error_in_se']

The paper's empirical column joins only for the Hawk campaigns' own records
(sidecar ``"campaign"`` one of :data:`PAPER_CAMPAIGNS`: ``"hawk"``, ``"hawk_rough"``):

>>> h = sid.datasets.load_maneuver("hawk", "pitch_3211")
>>> "empirical" in sid.estimation.estimate(h, "pitch", method="fdee").summary().columns
True

A model from a file (:mod:`sidlib.modelfile`) is given by its path, and the
result records its definition so that it can be rebuilt:

>>> r.info["model_definition"]["rig"], round(r.info["model_definition"]["airspeed_mps"], 4)
('pitch', 29.0356)
"""

from __future__ import annotations

import math
import os
import warnings

import numpy as np

from .. import exceptions, hawk, modelfile, models, transforms
from .._lazy import lazy_module
from .._threads import single_blas_thread
from ..exceptions import EstimationError, ModelError
from ..io import Maneuver, check_band, read_maneuver
from ..mle import MLProblem, minimize_ml
from .common import (FrequencyData, corrected_maneuver, eigenvalue_text, frequency_data,
                     input_units, prepare_maneuver, record_digest, servo_inputs,
                     trim_window, unstable_eigenvalue)
from .equation_error import fdee
from .filter_error import fem
from .output_error import fdoe
from .time_domain import tdoe
from ..models import (  # re-exported: these live in sidlib.models
    LONGITUDINAL_TRUTH,
    NonlinearModel,
    longitudinal_model,
    rk4_simulate,
    simulate_linear_batch,
)

scipy = lazy_module("scipy", "scipy.linalg")      # as in mle: scipy.special comes with it

__all__ = [
    "LONGITUDINAL_TRUTH",
    "METHODS",
    "PAPER_CAMPAIGNS",
    "STABILITY_MARGIN_SE",
    "UNSTABLE_START_LEVEL",
    "FrequencyData",
    "MLProblem",
    "NonlinearModel",
    "estimate",
    "estimate_file",
    "fdee",
    "fdoe",
    "fem",
    "frequency_data",
    "input_units",
    "longitudinal_model",
    "minimize_ml",
    "prepare_maneuver",
    "record_digest",
    "rk4_simulate",
    "simulate_linear_batch",
    "tdoe",
]

#: The estimation methods by name.
METHODS = {"fdee": fdee, "fdoe": fdoe, "tdoe": tdoe, "fem": fem}

#: Campaigns of the paper's Hawk (sidecar ``"campaign"``) whose fits get the
#: paper's empirical column: the quiet and the rough virtual rig.
PAPER_CAMPAIGNS = ("hawk", "hawk_rough")

#: Methods that need a time-domain record (not FrequencyData).
_TIME_DOMAIN = ("tdoe", "fem")


#: Rig models whose output equation needs the airspeed.
#: The rig models that take the run's airspeed (:func:`sidlib.modelfile.uses_airspeed`).
_NEEDS_AIRSPEED = tuple(n for n in models.RIG_MODELS if modelfile.uses_airspeed(n))


def _record_name(maneuver):
    if maneuver is None:
        return "the record"
    return str(maneuver.path or maneuver.name)


def _airspeed(name, maneuver, airspeed_mps):
    """A rig model's airspeed: the user's, else the sidecar's; finite and positive."""
    where = "airspeed_mps="
    v = airspeed_mps
    if v is None and maneuver is not None:
        v, where = maneuver.meta.get("airspeed_mps"), "the sidecar's airspeed_mps"
    if v is None:
        raise EstimationError(f"{_record_name(maneuver)}: model {name} needs the airspeed; "
                              "give airspeed_mps in the sidecar or airspeed_mps=... "
                              "(--airspeed)")
    try:
        f = float(v)
    except (TypeError, ValueError, OverflowError):
        f = math.nan
    if isinstance(v, bool) or not (math.isfinite(f) and f > 0):
        raise EstimationError(f"{_record_name(maneuver)}: {where} {v!r} for model {name}: "
                              "the airspeed must be a finite positive number of m/s")
    return f


def _resolve_model(model, maneuver=None, airspeed_mps=None):
    """A model object from a rig name, a model file or factory spec, or a model."""
    if isinstance(model, (str, os.PathLike)):
        spec = os.fspath(model)
        if airspeed_mps is not None and spec not in _NEEDS_AIRSPEED:
            # a TOML model, a factory or the roll model states its own constants: an
            # airspeed given for it would be silently ignored
            raise EstimationError(f"model {spec} uses no airspeed: airspeed_mps="
                                  f"{airspeed_mps!r} would not be used (give it only for "
                                  f"{', '.join(_NEEDS_AIRSPEED)})")
        v = (_airspeed(spec, maneuver, airspeed_mps) if spec in _NEEDS_AIRSPEED else None)
        return modelfile.load_model(spec, airspeed_mps=v)
    if model is None or not hasattr(model, "outputs"):
        raise EstimationError(f"model must be a rig name, a MODEL.toml path, "
                              f"'file.py:factory' or a model object, got {model!r}")
    return model


def _definition(spec, model, airspeed):
    """The model's JSON-able definition (None for a hand-built object)."""
    try:
        if isinstance(spec, (str, os.PathLike)) and ".py:" in os.fspath(spec):
            return modelfile.model_definition(spec)
        return modelfile.model_definition(model, airspeed_mps=airspeed)
    except ModelError:
        return None


#: The Table 2 column holding each rig model's paper values (heave_pitch: the pitch ones).
_PAPER_TABLE = {"pitch": "pitch", "yaw": "yaw", "roll": "roll", "heave_pitch": "pitch"}


def _warn_fixed_paper_values(model, free, maneuver):
    """Warn when a parameter left out of the fit keeps the paper's Table 2 value.

    A rig model's nominal values are the paper's estimates for the Hawk; a
    parameter not estimated stays at its nominal value.  On a record of the
    paper's own campaigns that is the paper's analysis; on any other it puts
    the Hawk's value into an answer about another aircraft, unasked.
    """
    if maneuver is not None and maneuver.meta.get("campaign") in PAPER_CAMPAIGNS:
        return
    table = hawk.TABLE2_ESTIMATES.get(_PAPER_TABLE.get(getattr(model, "name", None)), {})
    if not table:
        return
    fitted = set(model.free_names if free is None else free)
    fixed = [k for k in model.param_names if k not in fitted and k in table]
    if not fixed:                                 # the usual case: no pandas, no dict built
        return
    nominal = model.values()
    borrowed = [k for k in fixed if float(nominal[k]) == table[k]]
    if borrowed:
        units = getattr(model, "units", {})
        values = ", ".join(f"{k} = {table[k]:g} {units.get(k, '')}".rstrip() for k in borrowed)
        warnings.warn(
            f"{_record_name(maneuver)}: not estimated and fixed at the paper's Table 2 values "
            f"for the Hawk: {values}; unless they are this aircraft's, fix them at yours "
            f"(a model with .with_values(...)) or estimate them", exceptions.PaperValueWarning,
            stacklevel=4)


def _references(model, maneuver, reference):
    refs = {}
    if maneuver is not None and maneuver.truth:
        refs["truth"] = {k: v for k, v in maneuver.truth.items()
                         if k in getattr(model, "param_names", []) and isinstance(v, (int, float))}
    # the paper's "empirical" column belongs to the Hawk campaign only (its
    # sidecars say "campaign": "hawk"), never to a user's aircraft
    if maneuver is not None and maneuver.meta.get("campaign") in PAPER_CAMPAIGNS:
        emp = hawk.TABLE2_EMPIRICAL.get(getattr(model, "name", None))
        if emp:
            refs["empirical"] = dict(emp)
    refs.update(dict(reference or {}))
    return {k: v for k, v in refs.items() if v}


_OWN_WARNINGS = tuple(getattr(exceptions, n) for n in exceptions.__all__
                      if n.endswith("Warning"))


@single_blas_thread
def estimate(maneuver_or_data, model, method="fdoe", *, band_hz=None, df_hz=0.02, start=None,
             compat=None, servo=None, free=None, detrend=True, airspeed_mps=None, tol=1e-6,
             max_iter=50, on_singular="raise", reference=None, **kwargs):
    """Estimate a model's parameters from a maneuver or a plain record.

    Parameters
    ----------
    maneuver_or_data : Maneuver, tuple (t_s, u, z) or FrequencyData
        A maneuver (commands, gyros, attitudes, SI), or arrays: sample times
        [s], inputs (n_inputs, N) and outputs (n_outputs, N) in SI in the
        model's order (or DataFrames/dicts by name), or an already
        transformed record.
    model : str, path-like, LinearModel or NonlinearModel
        ``"pitch"``, ``"yaw"``, ``"roll"`` (the rig models of Sec. V, with
        ``V_T`` free for pitch and yaw), a ``MODEL.toml`` path or
        ``"file.py:factory"`` (:func:`sidlib.modelfile.load_model`), or any
        model object.
    method : {"fdoe", "fdee", "tdoe", "fem"}
        Frequency-domain output error (default), equation error,
        time-domain output error, or the time-domain filter-error method
        (process noise through a Kalman filter; the method for turbulence
        and for unstable aircraft, see :func:`fem`).
    band_hz : (float, float), Hz, optional
        Frequency band; default ``(2/T, 3 Hz)`` on the ``df_hz`` grid
        (checked with :func:`sidlib.io.check_band`).  Ignored by tdoe and
        fem.
    df_hz : float, Hz
        Frequency resolution (0.02 Hz as in the paper).
    start : mapping or EstimationResult, optional
        Starting values (fdoe: the fdee estimates by default; fdee: zeros;
        tdoe and fem: the fdoe estimates for a linear model, else nominal
        values; tdoe starts from the nominal values when the fdoe fit is
        unstable).  A mapping's names must be the model's parameters (or
        the estimator's own: ``x0_*``, ``bias_*`` ...); a misspelt one is an
        error.
    compat : CompatibilityResult, dict or path, optional
        Gyro corrections applied to ``p, q, r`` first (Eq. 12).
    servo : {"paper", "none"}, path, sidlib.actuator.Servo or dict, optional
        Actuator model for command columns: the sidecar's ``actuator`` by
        default (a command without one is refused); ``"paper"`` for the
        paper's Eq. 13 servo, ``"none"`` to take commands as deflections,
        ``"SERVO.json"`` for your bench-fitted one (``sidlib servo --json``)
        (see :func:`~sidlib.estimation.common.prepare_maneuver`).
    free : list of str, optional
        Parameters to estimate (default the model's free ones); the others
        stay at the model's values.  A rig model's values are the paper's
        Table 2 estimates for the Hawk: to fix one for another aircraft,
        give a model with it set, e.g. ``sid.models.pitch_model(V).with_values(V_T=V)``
        (a Table 2 value left fixed is warned of, PaperValueWarning).
    detrend : bool
        Remove the trim (the mean before the input starts) from a maneuver.
    airspeed_mps : float, m/s, optional
        Airspeed of a rig model's output equation (default the maneuver's
        sidecar; one of the two is required for pitch and yaw, finite and
        positive).
    tol : float
        Relative cost change for convergence.
    max_iter : int
        Iteration limit.
    on_singular : {"raise", "warn"}
        Singular information matrix handling.
    reference : dict, optional
        Extra reference columns; a maneuver's truth is added automatically,
        and the paper's empirical values for the Hawk campaign's records
        (sidecar ``"campaign": "hawk"``).
    **kwargs
        Passed to the method (``boundary``, ``estimate_x0``, ``bias``,
        ``delay_start``, fem's ``process_noise`` and ``gust_state`` ...).

    Returns
    -------
    sidlib.results.EstimationResult
        ``info["model_definition"]`` (see
        :func:`sidlib.modelfile.model_definition`; None for a hand-built
        model), ``info["fit"]`` (per output: residual RMS, R², Theil's U) and
        ``info["warnings"]`` (the messages of sidlib's warnings raised on
        the way).

    Raises
    ------
    EstimationError
        Unknown method, unusable data, a command without an actuator model,
        or a rig model without a valid airspeed.  tdoe: its fdoe start is
        unstable or not clearly stable (:data:`STABILITY_MARGIN_SE`; an
        unstable aircraft flown under feedback, whose response output
        error, simulating open loop, cannot follow) and tdoe's fit lies
        outside fdoe's bounds (chi-squared beyond
        :data:`UNSTABLE_START_LEVEL`) or cannot be computed; the message
        names fem.
    ManeuverError
        A band the record cannot support, or missing columns.
    ModelError
        A model file or factory that cannot be loaded.
    IdentifiabilityError
        Outputs that do not vary, inputs with no energy on the band, or
        parameters the data cannot separate.

    Warns
    -----
    FitWarning
        An output the model explains little of (R² below
        :data:`~sidlib.estimation.common.MIN_R_SQUARED`); for fdoe and fdee
        a fitted model that is unstable, whose open-loop response diverges
        (the message gives the band's R², ``info["fit_band"]``, and names
        fem).
    ActuatorLimitWarning, CompatibilityWarning
        See :func:`~sidlib.estimation.common.prepare_maneuver`.
    PaperValueWarning
        A rig model's parameter left out of ``free`` keeps the paper's
        Table 2 value for the Hawk, on a record not of the paper's campaigns
        (:data:`PAPER_CAMPAIGNS`).
    """
    if method not in METHODS:
        raise EstimationError(f"unknown method {method!r}; choose from {sorted(METHODS)}")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = _estimate(maneuver_or_data, model, method, band_hz=band_hz, df_hz=df_hz,
                        start=start, compat=compat, servo=servo, free=free, detrend=detrend,
                        airspeed_mps=airspeed_mps, tol=tol, max_iter=max_iter,
                        on_singular=on_singular, reference=reference, **kwargs)
    msgs = res.info.setdefault("warnings", [])
    for w in caught:
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno, source=w.source)
        text = str(w.message)
        if issubclass(w.category, _OWN_WARNINGS) and text not in msgs:
            msgs.append(text)
    return res


def _fair_start(fit, model):
    """Whether an fdoe fit is a start tdoe can begin from: converged, and stable.

    Output error simulates open loop, so tdoe refuses an unstable start; a
    start from an fdoe fit that wandered off (an output of noise alone) would
    be refused as "the starting values" though the model's own are stable.
    """
    if not fit.converged:
        return False
    try:
        A = model.matrices(dict(fit.params))[0]
    except Exception:  # noqa: BLE001 - not a linear model: nothing to judge
        return True
    return unstable_eigenvalue(A) is None          # tdoe's own test of its start


#: Level of the test that tdoe's fit agrees with an fdoe fit of the same record that is
#: unstable or not clearly stable (chi-squared on the shared parameters); beyond it tdoe
#: refuses.
UNSTABLE_START_LEVEL = 1e-3

#: An fdoe fit whose largest real part of an eigenvalue is within this many standard errors
#: of zero (or above) is not clearly stable: tdoe's fit is then checked against it.
STABILITY_MARGIN_SE = 3.0

#: What tdoe says of a record whose fdoe fit suggests an unstable aircraft.  A nearly
#: unstable one (Ma = +2 of tests/short_period.py, root -0.29 1/s) flown under feedback
#: through a gust is refused too (6 of 20, benchmarks/unstable_feedback.py --ma 2): fdoe is
#: 8-13 s.e. off there, tdoe's plain bounds 10-30 times too small, and its 13 kept fits no
#: better (Mq 4.3 sd off); open loop (--gain 0), 1 of 20, a fit within 2.1 corrected s.e.
_UNSTABLE_CURE = ("the record is likely of an unstable or nearly unstable aircraft, flown under "
                  "feedback or through turbulence, which output error in the time domain "
                  "cannot fit (it simulates the model open loop) and fdoe fits only with a "
                  "bias (from the turbulence the feedback carries into the input); use "
                  "method='fem' (--method fem, the filter-error method, with hold='zoh', "
                  "--hold zoh, when a digital controller holds the surface between samples)")


def _largest_real_part(model, params):
    """The largest real part of an eigenvalue of the model's A at ``params`` [1/s]."""
    A = model.matrices(params)[0]
    return float(np.max(np.linalg.eigvals(A).real)) if np.size(A) else -math.inf


def _unstable_start_note(first, model):
    """What an fdoe fit says of the record's stability, or None when it is clearly stable.

    A converged frequency-domain fit that is unstable is what an unstable
    aircraft flown under feedback gives (its record stays bounded, its
    Fourier transform exists; output error in the time domain simulates it
    open loop and cannot follow it).  So is one whose stability is within
    :data:`STABILITY_MARGIN_SE` standard errors (the delta method on the
    largest real part of an eigenvalue of A): tdoe, started from it, can
    end at a stable model far from the truth.  None also when the fit did
    not converge or the model is not linear.
    """
    if not first.converged:
        return None
    params = dict(first.params)
    try:
        worst = unstable_eigenvalue(model.matrices(params)[0])
        lam = _largest_real_part(model, params)
        grad = np.zeros(len(params))
        for i, (k, v) in enumerate(params.items()):
            h = 1e-6 * max(abs(v), 1e-3)
            grad[i] = (_largest_real_part(model, {**params, k: v + h})
                       - _largest_real_part(model, {**params, k: v - h})) / (2 * h)
    except Exception:  # noqa: BLE001 - not a linear model
        return None
    if worst is not None:
        return (f"fdoe fits this record with an unstable model (eigenvalue "
                f"{eigenvalue_text(worst)} 1/s)")
    cov = first.cov.loc[list(params), list(params)].to_numpy(float)
    se = float(np.sqrt(max(grad @ cov @ grad, 0.0)))
    tol = 1e-6 * max(1.0, abs(lam))                 # a pole on the axis (roll) is not one
    if np.isfinite(se) and lam + STABILITY_MARGIN_SE * se > tol:
        return (f"fdoe's fit of this record is not clearly stable (largest real part of an "
                f"eigenvalue {lam:.3g} +- {se:.2g} 1/s)")
    return None


def _start_disagreement(res, first):
    """Chi-squared distance of tdoe's estimate from fdoe's, and its degrees of freedom.

    On the parameters the two share, in fdoe's covariance: where both are
    consistent and tdoe the more efficient, the difference's covariance is
    fdoe's less tdoe's (Hausman, Econometrica 46(6), 1978), so fdoe's alone
    errs on the side of agreement.  The smaller of the plain and the corrected
    distance (under turbulence either bound may be optimistic).  NaN when
    neither covariance is usable.
    """
    names = [k for k in first.params.index if k in res.params.index]
    d = (res.params[names] - first.params[names]).to_numpy(float)
    best = math.inf
    for cov in (first.cov, first.cov_corrected):
        if cov is None:
            continue
        try:
            d2 = float(d @ np.linalg.solve(cov.loc[names, names].to_numpy(float), d))
        except np.linalg.LinAlgError:
            continue
        if np.isfinite(d2) and d2 >= 0:
            best = min(best, d2)
    return (best if math.isfinite(best) else math.nan), len(names)


def _refuse_stable_fit_of_unstable_record(res, first, note):
    """tdoe against an fdoe fit that is not clearly stable: refuse when they disagree.

    On an unstable aircraft flown under feedback the fdoe fit is unstable
    (tdoe then starts from the stable nominal values) or stable within its
    errors (tdoe starts from it), and tdoe converges to a stable model more
    than 10 standard errors from the truth, sometimes with no warning.  A
    stable aircraft whose fdoe fit is near the stability boundary by chance
    gives a tdoe fit within fdoe's bounds, and passes; a clearly stable fdoe
    fit (every committed record) is not checked.
    """
    d2, p = _start_disagreement(res, first)
    # the chi-squared quantile (as mle's gust test; scipy.stats costs ~0.8 s of import)
    if not (math.isfinite(d2)
            and d2 > 2.0 * scipy.special.gammaincinv(0.5 * p, 1.0 - UNSTABLE_START_LEVEL)):
        return
    worst = max((k for k in res.params.index if k in first.params.index),
                key=lambda k: abs(res.params[k] - first.params[k]) / first.std_errors[k])
    raise EstimationError(
        f"tdoe: {note}, and tdoe's stable fit contradicts it "
        f"(chi-squared {d2:.3g} on {p} parameters; the largest single difference {worst} "
        f"{res.params[worst]:.3g} against fdoe's {first.params[worst]:.3g} +- "
        f"{first.std_errors[worst]:.2g}): "
        f"{_UNSTABLE_CURE}")


#: Name prefixes of the estimators' own parameters beside the model's (initial and final
#: states, output biases; fem's gust and vibration terms and noise intensities).
_NUISANCE_PREFIXES = ("x0_", "xT_", "bias_", "tau_", "f_", "freq_", "zeta_")


def _check_start_names(start, model):
    """A start given as a mapping names parameters the fit has, or is an error.

    A misspelt name was ignored, and the fit started elsewhere than asked.
    A result or a Series (another fit's estimates) may hold more names.
    """
    if not isinstance(start, dict):
        return
    names = set(getattr(model, "param_names", ()) or getattr(model, "params", {}) or ())
    if not names:
        return                        # a model that does not list its parameters
    unknown = [k for k in start if k not in names and not str(k).startswith(_NUISANCE_PREFIXES)]
    if unknown:
        verb = "is not a parameter" if len(unknown) == 1 else "are not parameters"
        raise EstimationError(f"start: {', '.join(map(repr, unknown))} {verb}"
                              f" of model {getattr(model, 'name', '')} "
                              f"({', '.join(sorted(names))})")


def _estimate(maneuver_or_data, model, method, *, band_hz, df_hz, start, compat, servo, free,
              detrend, airspeed_mps, tol, max_iter, on_singular, reference, **kwargs):
    maneuver = maneuver_or_data if isinstance(maneuver_or_data, Maneuver) else None
    name = kwargs.pop("name", "")
    spec = model
    model = _resolve_model(model, maneuver, airspeed_mps)
    _check_start_names(start, model)
    _warn_fixed_paper_values(model, free, maneuver)
    definition = _definition(spec, model, airspeed_mps)
    refs = _references(model, maneuver, reference)
    common = dict(start=start, free=free, tol=tol, max_iter=max_iter, on_singular=on_singular,
                  reference=refs, **kwargs)
    if isinstance(maneuver_or_data, FrequencyData):
        if method in _TIME_DOMAIN:
            raise EstimationError(f"{method} needs a time-domain record, not FrequencyData")
        res = METHODS[method](model=model, data=maneuver_or_data, name=name, **common)
        res.info["model_definition"] = definition
        return res
    if maneuver is not None:
        # the gyros corrected once: the record to fit, and what a validation must correct alike
        corrected = None if compat is None else corrected_maneuver(maneuver, model, compat,
                                                                    stacklevel=5)
        t, U, Z = prepare_maneuver(maneuver if corrected is None else corrected, model,
                                   servo=servo, detrend=detrend)
        name = name or maneuver.name
        if method not in _TIME_DOMAIN:
            default = band_hz is None
            band_hz = (transforms.default_band(maneuver.duration_s, df_hz=df_hz)
                       if default else tuple(float(b) for b in band_hz))
            check_band(maneuver, band_hz, default=default)
    else:
        try:
            t, U, Z = maneuver_or_data
        except (TypeError, ValueError):
            raise EstimationError("maneuver_or_data must be a Maneuver, a (t_s, u, z) tuple "
                                  "or FrequencyData") from None
    if method in _TIME_DOMAIN:
        start_note = None                  # which start tdoe/fem took, when not the usual
        unstable_note = None               # tdoe: the fdoe fit is not clearly stable
        if start is None and hasattr(model, "frequency_response"):
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # only a starting value: tdoe judges
                    # from fdee's plain start: fem's roll optimum sits at a rounding floor
                    # where a 3e-9 change of this start moved its standard errors by 3e-6
                    first = fdoe(t, U, Z, model, band_hz=band_hz, df_hz=df_hz,
                                 free=free, on_singular="warn", time_response=False,
                                 warn=False, start="fdee")
                common["start"] = first.params
                if method == "tdoe":
                    unstable_note = _unstable_start_note(first, model)
                if method == "tdoe" and not _fair_start(first, model):
                    common["start"] = None
                    start_note = "nominal (the fdoe start did not converge to a stable model)"
            except Exception:  # noqa: BLE001 - fall back to the nominal values
                common["start"] = None
                start_note = "nominal (no fdoe start)"
        if maneuver is not None and detrend:
            # the trim's mean was subtracted: tdoe puts its error into the corrected
            # bounds; fem tests it for a constant offset (a gust during the trim)
            common["trim"] = trim_window(maneuver, t, U)
        if unstable_note is None:
            res = METHODS[method](t, U, Z, model, name=name, **common)
        else:
            try:
                res = METHODS[method](t, U, Z, model, name=name, **common)
            except exceptions.IdentifiabilityError as e:
                # not a want of excitation: a stable model cannot follow the record
                raise EstimationError(
                    f"tdoe: {unstable_note}: {_UNSTABLE_CURE}. (tdoe: {e})") from e
            _refuse_stable_fit_of_unstable_record(res, first, unstable_note)
        if start_note is not None:
            res.info["start"] = start_note
    else:
        if maneuver is not None:
            common["servo_inputs"] = servo_inputs(maneuver, model, servo)
        res = METHODS[method](t, U, Z, model, band_hz=band_hz, df_hz=df_hz, name=name, **common)
    res.info["model_definition"] = definition
    if maneuver is not None:
        res.info["record"] = _record_name(maneuver)
        res.info["output_units"] = {o: maneuver.data_units.get(o, "") for o in model.outputs}
        res.info["input_units"] = input_units(maneuver, model)
        res.info["record_digest"] = record_digest(maneuver, model)
        if corrected is not None:
            res.info["compat"] = dict(corrected.meta["compat"])
    return res


def estimate_file(csv_path, model_name, method="fdoe", band_hz=None, df_hz=0.02,
                  compat_path=None, **kwargs):
    """Estimate from a maneuver file: what ``sidlib estimate`` runs.

    Parameters
    ----------
    csv_path : str or path-like
        ``MANEUVER.csv`` (with its ``MANEUVER.json`` sidecar).
    model_name : str, path-like or model
        A rig model (``"pitch"``, ``"yaw"``, ``"roll"``), a ``MODEL.toml``
        path, ``"file.py:factory"``, or a model object (as for
        :func:`estimate`).
    method : {"fdoe", "fdee", "tdoe", "fem"}
        Estimation method.
    band_hz : (float, float), Hz, optional
        Band (default ``(2/T, 3 Hz)``).
    df_hz : float, Hz
        Frequency resolution.
    compat_path : str or path-like, optional
        A ``sidlib compat --json`` file whose gyro corrections are applied.
    **kwargs
        Passed to :func:`estimate` (``servo``, ``airspeed_mps`` ...).

    Returns
    -------
    sidlib.results.EstimationResult
    """
    m = read_maneuver(csv_path)
    return estimate(m, model_name, method=method, band_hz=band_hz, df_hz=df_hz,
                    compat=compat_path, **kwargs)
