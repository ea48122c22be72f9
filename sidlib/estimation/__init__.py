"""Parameter estimation: equation error and output error, frequency and time domain.

One maximum-likelihood core (:mod:`sidlib.mle`, modified Newton–Raphson
with Levenberg–Marquardt safeguarding for the cost of Eq. 17, S_vv from
Eq. 21) is shared by three methods, one module each:

fdee      frequency-domain equation error with per-input delays (Eqs. 18–19),
          module :mod:`.equation_error`
fdoe      frequency-domain output error with per-input delays (Eqs. 14–17,
          20–23), module :mod:`.output_error`
tdoe      time-domain output error for linear and user-written nonlinear
          models, module :mod:`.tdoe`
fem       time-domain filter error: output error with a steady-state Kalman
          filter for process noise (turbulence), linear models, stable or
          not, module :mod:`.filter_error`
estimate  the front end: a maneuver (or plain arrays) and a model in, an
          :class:`~sidlib.results.EstimationResult` out
estimate_file  the same from a maneuver file (the ``sidlib estimate`` command)

Data preparation and result assembly shared by the three live in
:mod:`.common`.  The import graph inside the package runs one way:
``common`` <- ``equation_error`` <- ``output_error``, ``common`` <- ``tdoe``,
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
['estimate', 'std_error', 'pct_error', 'std_error_corrected', 'truth', 'empirical']
"""

from __future__ import annotations

from .. import models, transforms
from ..exceptions import EstimationError
from ..io import Maneuver, check_band, read_maneuver
from ..mle import MLProblem, minimize_ml
from .common import FrequencyData, frequency_data, prepare_maneuver
from .equation_error import fdee
from .filter_error import fem
from .output_error import fdoe
from .tdoe import (
    LONGITUDINAL_TRUTH,
    NonlinearModel,
    longitudinal_model,
    rk4_simulate,
    simulate_linear_batch,
    tdoe,
)

__all__ = [
    "LONGITUDINAL_TRUTH",
    "METHODS",
    "FrequencyData",
    "MLProblem",
    "NonlinearModel",
    "estimate",
    "estimate_file",
    "fdee",
    "fdoe",
    "fem",
    "frequency_data",
    "longitudinal_model",
    "minimize_ml",
    "prepare_maneuver",
    "rk4_simulate",
    "simulate_linear_batch",
    "tdoe",
]

#: The estimation methods by name.
METHODS = {"fdee": fdee, "fdoe": fdoe, "tdoe": tdoe, "fem": fem}

#: Methods that need a time-domain record (not FrequencyData).
_TIME_DOMAIN = ("tdoe", "fem")


def _resolve_model(model, maneuver=None, airspeed_mps=None):
    if isinstance(model, str):
        kw = {}
        if model in ("pitch", "yaw", "dutch_roll", "heave_pitch"):
            v = airspeed_mps
            if v is None and maneuver is not None and maneuver.airspeed_mps:
                v = maneuver.airspeed_mps
            if v is not None:
                kw["airspeed_mps"] = float(v)
        return models.rig_model(model, **kw)
    return model


def _references(model, maneuver, reference):
    refs = {}
    if maneuver is not None and maneuver.truth:
        refs["truth"] = {k: v for k, v in maneuver.truth.items()
                         if k in getattr(model, "param_names", []) and isinstance(v, (int, float))}
    emp = getattr(models, "HAWK_EMPIRICAL", {}).get(getattr(model, "name", None))
    if emp:
        refs["empirical"] = dict(emp)
    refs.update(dict(reference or {}))
    return {k: v for k, v in refs.items() if v}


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
    model : str, LinearModel or NonlinearModel
        ``"pitch"``, ``"yaw"``, ``"roll"`` (the rig models of Sec. V, with
        ``V_T`` free for pitch and yaw) or any model object.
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
        values).
    compat : CompatibilityResult, dict or path, optional
        Gyro corrections applied to ``p, q, r`` first (Eq. 12).
    servo : sidlib.actuator.Servo, optional
        Actuator model for the commands; the sidecar's (or the paper's
        Eq. 13 servo) by default.
    free : list of str, optional
        Parameters to estimate.
    detrend : bool
        Remove the trim (the mean before the input starts) from a maneuver.
    airspeed_mps : float, m/s, optional
        Airspeed of a rig model's output equation (default the maneuver's).
    tol : float
        Relative cost change for convergence.
    max_iter : int
        Iteration limit.
    on_singular : {"raise", "warn"}
        Singular information matrix handling.
    reference : dict, optional
        Extra reference columns; a maneuver's truth and the paper's empirical
        values are added automatically for the rig models.
    **kwargs
        Passed to the method (``boundary``, ``estimate_x0``, ``bias``,
        ``delay_start``, fem's ``process_noise`` ...).

    Returns
    -------
    sidlib.results.EstimationResult

    Raises
    ------
    EstimationError
        Unknown method or unusable data.
    ManeuverError
        A band the record cannot support, or missing columns.
    IdentifiabilityError
        Parameters the data cannot separate.
    """
    if method not in METHODS:
        raise EstimationError(f"unknown method {method!r}; choose from {sorted(METHODS)}")
    maneuver = maneuver_or_data if isinstance(maneuver_or_data, Maneuver) else None
    name = kwargs.pop("name", "")
    model = _resolve_model(model, maneuver, airspeed_mps)
    refs = _references(model, maneuver, reference)
    common = dict(start=start, free=free, tol=tol, max_iter=max_iter, on_singular=on_singular,
                  reference=refs, **kwargs)
    if isinstance(maneuver_or_data, FrequencyData):
        if method in _TIME_DOMAIN:
            raise EstimationError(f"{method} needs a time-domain record, not FrequencyData")
        return METHODS[method](model=model, data=maneuver_or_data, name=name, **common)
    if maneuver is not None:
        t, U, Z = prepare_maneuver(maneuver, model, servo=servo, compat=compat, detrend=detrend)
        name = name or maneuver.name
        if method not in _TIME_DOMAIN:
            band_hz = (transforms.default_band(maneuver.duration_s, df_hz=df_hz)
                       if band_hz is None else tuple(float(b) for b in band_hz))
            check_band(maneuver, band_hz)
    else:
        try:
            t, U, Z = maneuver_or_data
        except (TypeError, ValueError):
            raise EstimationError("maneuver_or_data must be a Maneuver, a (t_s, u, z) tuple "
                                  "or FrequencyData") from None
    if method in _TIME_DOMAIN:
        if start is None and hasattr(model, "frequency_response"):
            try:
                common["start"] = fdoe(t, U, Z, model, band_hz=band_hz, df_hz=df_hz, free=free,
                                       on_singular="warn", time_response=False,
                                       warn=False).params
            except Exception:  # noqa: BLE001 - fall back to the nominal values
                common["start"] = None
        return METHODS[method](t, U, Z, model, name=name, **common)
    return METHODS[method](t, U, Z, model, band_hz=band_hz, df_hz=df_hz, name=name, **common)


def estimate_file(csv_path, model_name, method="fdoe", band_hz=None, df_hz=0.02,
                  compat_path=None, **kwargs):
    """Estimate from a maneuver file: what ``sidlib estimate`` runs.

    Parameters
    ----------
    csv_path : str or path-like
        ``MANEUVER.csv`` (with its ``MANEUVER.json`` sidecar).
    model_name : {"pitch", "yaw", "roll"}
        Rig model.
    method : {"fdoe", "fdee", "tdoe", "fem"}
        Estimation method.
    band_hz : (float, float), Hz, optional
        Band (default ``(2/T, 3 Hz)``).
    df_hz : float, Hz
        Frequency resolution.
    compat_path : str or path-like, optional
        A ``sidlib compat --json`` file whose gyro corrections are applied.
    **kwargs
        Passed to :func:`estimate`.

    Returns
    -------
    sidlib.results.EstimationResult
    """
    m = read_maneuver(csv_path)
    return estimate(m, model_name, method=method, band_hz=band_hz, df_hz=df_hz,
                    compat=compat_path, **kwargs)
