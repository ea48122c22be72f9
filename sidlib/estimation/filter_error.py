"""Filter-error method: output error with a Kalman filter for the process noise.

Output error (:func:`sidlib.estimation.tdoe`) simulates the model open loop
and assumes that all the misfit is measurement noise.  When the state
equations are themselves disturbed — turbulence, gusts, unmodelled forcing —
its residuals are coloured, its bounds optimistic and its estimates scattered;
on an unstable aircraft the simulation diverges and it fails outright.  The
filter-error method (Jategaonkar 2015, ch. 5; Maine & Iliff 1986) models
the disturbance,

.. math::

    \\dot x = A x + B u(t - \\tau) + F w, \\qquad z_k = C x_k + D u_k + v_k,

with ``w`` unit white process noise and ``v`` white measurement noise of
covariance ``R``, and replaces the simulation by the one-step prediction of a
steady-state Kalman filter.  On the exact first-order-hold discretisation
``x_{k+1} = Φ x_k + G0 u_k + G1 u_{k+1} + w_k`` (``w_k`` of covariance
``Qd = ∫ e^{As} F Fᵀ e^{Aᵀs} ds``, Van Loan's block exponential), the
a-priori covariance ``P`` solves the discrete algebraic Riccati equation
(:func:`scipy.linalg.solve_discrete_are`), ``K = P Cᵀ (C P Cᵀ + R)⁻¹``, and

.. math::

    ν_k = z_k − C x̃_k − D u_k, \\qquad
    x̃_{k+1} = Φ (x̃_k + K ν_k) + G0 u_k + G1 u_{k+1}.

The predictor matrix ``Φ (I − K C)`` is stable even when ``Φ`` is not (the
Riccati solution is the stabilising one), which is why the method works on
unstable aircraft.  The cost is the negative log-likelihood of the innovations

.. math::

    J = Σ_k ν_kᵀ B⁻¹ ν_k + N \\ln|B|, \\qquad B = C P Cᵀ + R .

Parameters
----------
The model parameters and the process-noise distribution ``F`` are estimated
together: by default ``F`` is diagonal, one intensity ``f_<state>`` per state
(unit: state unit per √s); a ``process_noise`` mapping instead names gust
inputs with a fixed distribution column each, and one intensity ``f_<gust>``.
The intensities are bounded below by zero; one that ends at zero is
reported as fixed there (its sensitivity vanishes, it has no bound).

Relaxation (the choice made here)
---------------------------------
As in Maine & Iliff and Jategaonkar, the minimisation alternates two steps:

1. with ``B`` held at the sample covariance of the innovations,
   ``B̂ = (1/N) Σ ν νᵀ`` (the maximum-likelihood estimate of ``B`` for fixed
   parameters), the model parameters and ``F`` take modified Newton–Raphson
   (Gauss–Newton) steps on ``Σ νᵀ B̂⁻¹ ν`` — done by the shared core
   :func:`sidlib.mle.minimize_ml` on the innovations whitened by the Cholesky
   factor of ``B̂`` (unit weighting), with the filter's gain computed from the
   current ``R``;
2. the measurement noise is updated from the innovations,
   ``R = diag(B̂ − C P(R) Cᵀ)`` (measurement noise is independent between
   channels), solved for ``R`` with the parameters fixed (``P`` depends on
   ``R``; the plain update ``R ← diag(B̂ − C P Cᵀ)`` with the old ``P``
   overshoots and can diverge).  This is the "F–R" relation of Jategaonkar
   sec. 5.6: a process noise that explains more of the innovations leaves
   less for ``R``.  When no positive ``R`` satisfies it for a channel, ``R``
   is floored at ``1e-3 B̂`` for it (the compensation; a warning says so).

Step 1 is the prediction-error criterion with a fixed weighting, whose
minimiser is the Kalman predictor whatever the weighting; step 2 makes the
model's innovation covariance agree with the sample one, which is the
remaining stationarity condition of ``J``.  The two steps repeat until ``R``
changes by less than ``relax_tol``.  (SIDPAC-style direct estimation of the
gain, i.e. ``K`` as free parameters, needs ``n·r`` parameters instead of
``n`` and loses the physical ``F``; it is not used.)

Sensitivities and bounds
------------------------
The sensitivities of the innovations are central finite differences of the
whole filter (discretisation, Riccati solution, gain and propagation),
all perturbed parameter sets in one batch — analytic ones need the
derivative of the Riccati solution, which costs more code than it saves time
at rig-model sizes.  The Cramér–Rao bounds are the inverse of the information
of the innovations ``Σ (∂ν/∂θ)ᵀ B̂⁻¹ (∂ν/∂θ)``; with a correct noise model the
innovations are white and these bounds are honest, which the Monte Carlo tests
check (the coloured-residual correction is reported too, as a diagnostic).

Cost: per iteration one batched discretisation, one batched Riccati
solution (structure-preserving doubling, all ``2 n_p + 1`` parameter sets
at once) and one batched filter pass; a rig-model fit takes 1–3 s.  After
the relaxation has converged, polishing cycles pin the optimum to ~1e-8
relative (module constants ``_PIN_STEP`` etc.), so the result does not
depend on the path of the iterations.

Coloured gusts as states
------------------------
White process noise cannot represent a disturbance correlated over times
comparable with the aircraft's.  ``gust_state`` adds, per gust, a
shaping-filter state ``w_g' = −w_g/τ + f_g e`` (first-order Gauss–Markov,
rms ``f_g √(τ/2)``) entering the state equations through a column: like a
state (``"w"``: ``A[:, w]``, the air-velocity gust), through chosen rows
(``{"q": "w"}``), or a fixed column; ``τ`` known or estimated
(``tau_<name>``) and ``f_g`` estimated as the process-noise intensity
(Jategaonkar 2015, sec. 5.2; Maine & Iliff, ch. 8).  The augmented model
is filtered as above (the gust state is not measured).  The rig's own gusts
are given by :func:`sidlib.rig.gust_state`.

A structural mode as output states
----------------------------------
A lightly damped structural vibration of the model (the rig's 8 Hz mode,
Fig. 6) is a coloured disturbance of the *outputs*, not of the rigid-body
states: white process noise on ``q`` chases it and biases the damping.
``vibration_state`` adds it as two unmeasured states, the angle ``a`` and
rate ``a'`` of ``a'' + 2ζω a' + ω² a = f_vib e``, with ``a`` added to the
named attitude outputs and ``a'`` to the rate outputs; ``f_vib`` is
estimated as a process-noise intensity, the frequency and damping known
(read off the spectrum) or estimated (``freq_vib``, ``zeta_vib``).  The
model is augmented as a :class:`~sidlib.models.LinearModel` (the fitted
model keeps the states) and filtered as above.  The rig's own mode is
:func:`sidlib.rig.vibration_state`.

What the Monte Carlo says
-------------------------
*The disturbance the model assumes.*  White process noise (small-UAV
short period, 40 seeds, the slow test): bounds within [0.75, 1.33] of the
scatter, bias under 0.3 scatter, less scatter than output error.  A
first-order gust of 0.5 s correlation time entering like ``w``
(``x' = A x + A[:, w] w_g``, rms 1 m/s at 25 m/s, 10 s, 32 seeds): with
``gust_state`` the scatter/s.e. is 0.82–1.21 and the bias at most 0.37
scatter (``M_de``; the bias is known to ±0.18), output error scatters 40–4000
times more (its fits wander); the same fits with white process noise on
every state instead are biased by 1.4–9.8 scatters with scatter/s.e.
1.4–2.1 — a coloured gust needs its state.

*A user's record and the trim.*  :func:`sidlib.estimate` takes the signals
about their trim mean; under a gust that mean holds the gust's response, a
constant offset on the whole record that the filter cannot explain.  On the
generic short period (``tests/short_period.py``: white gust 0.02 rad/√s on
``alpha'``, 20 s at 50 Hz, 30 seeds) default fem's ``Ma`` scattered 3.7
times its bound (bias 0.9 scatter), at 0.06 rad/√s 7 of 30 fits ended far
off (``Ma`` −354 to −9114), as did the unstable variant's bounds (4.8) and
the coloured gust's with ``gust_state``; with output biases
(``bias=[outputs]``) the same records give s.e./scatter 0.77–1.08 (white),
0.91–1.09 (gust state), 0.95–1.25 (unstable, ``Ma = +5`` under feedback),
|bias| at most 0.6 scatter (at 0.06 rad/√s: 0.58–1.08, ``Za`` biased by
1.0).  ``fem(trim=...)`` (passed by
:func:`sidlib.estimate`) tests for the offset and warns when biases would
move a parameter by more than a standard error.

*The rig models under a slow gust (issue 13).*  The pitch, yaw and roll
models (Eqs. 2–4) with a first-order gust of 0.5 s entering one state
equation like the stiffness state (``q' += m_w w_g``, ``r' += n_v v_g``;
roll ``p' += l_p p_g``), rms 0.4 m/s (roll 0.4 rad/s), 12 s at 100 Hz,
3-2-1-1 through the paper's servo, white measurement noise
(``tests/gust_cases.py``; ``benchmarks/fem_gust_montecarlo.py``, 100 seeds
per axis, seed 2024; every fit started at the model's nominal values, the
truth), fitted with the gust as a state
(``gust_state={"g": {"enters": {"q": "w"}, "tau_s": 0.5}}`` and its like):
s.e./scatter 0.89–1.10 (pitch), 0.93–1.03 (yaw), 0.91–0.99 (roll) for
every parameter, |bias| at most 0.26 scatter (pitch ``m_q``; ``V_T`` 0.17,
the others 0.15 or less), the intensity ``f_g`` 0.95–1.10 with bias
−0.13 to −0.20.  With ``τ`` estimated too (from 0.5 s) the same:
0.89–1.10, |bias| at most 0.24, and ``tau_g`` itself 0.90–0.97 with
bias under 0.12 (12 s hold few correlation times: ``tau_g`` scatters by
37–40 %, correlated −0.4 to −0.5 with ``f_g``, but its bound says so).
On the same records output error scatters more: tdoe 1.5–36 times fem's
(``V_T`` 26–28, the delays 4–36), fdoe 1.6–25; their plain bounds are
0.07–0.49 (tdoe) and 0.29–2.0 (fdoe) of the scatter.  So on these
records the issue-13 targets for fem hold with the method as described
above (nothing had to change: starting intensities, relaxation, F–R
compensation, gust state started at zero like the records' gust).
A second set (seed 7, 100 seeds per axis, τ known): 0.87–1.20 (pitch
``m_q`` 1.20), |bias| at most 0.17 (``f_g``), 0.14 for the model
parameters.  The same records fitted with white process noise on every
state instead of the gust state: bounds 0.25–0.82 of the scatter and
biases up to 4.7 scatters (roll ``l_p``) — the 0.5 s gust needs its state.
The start matters a little: from 0.8 times the truth one of nine records
(three per axis) ends at a second fixed point of the relaxation (yaw, cost
0.28 higher, ``n_r`` 0.7 s.e. away); from fdoe's estimate, the start
:func:`sidlib.estimation.estimate` uses, all nine agree with the fit
started at the truth to 1e-5 s.e.

*The virtual rig* (``benchmarks/fem_rig_vibration.py``: 12 s, pitch and
yaw 3-2-1-1, roll doublet, the rough campaign's turbulence 0.9 % without its
model error, gyros corrected by the compatibility check, default process
noise, seeds from 20000; fits that did not converge or records that reached
a rig stop are left out).  The rig's gusts are not slow (correlation times
L/V = 0.017 s, 4b/(πV) = 0.033 s: one to three samples), so white process
noise is the right model for them; an earlier 8-seed run found the gust
state (:func:`sidlib.rig.gust_state`) worse (biases up to 5 scatters).
What biases fem on pitch and yaw is the 8 Hz structural vibration: fem
without the mode gives ``m_q`` −4.25 against −3.79 (1.0 scatter, 29
seeds; on the unit tests' record with only the resonance, 30 seeds,
``m_w``, ``m_q``, ``m_eta`` are off by 2.1–4.4 scatters) and ``n_r`` −1.91
against −1.67 (0.75, 23 seeds), scattering up to 1.4 (pitch) and 2.7 (yaw)
times more than output error, with s.e./scatter 0.33–0.77 (bounds 1.3–3
times optimistic).  With ``vibration_state=sid.rig.vibration_state(axis)``
(21 converged fits per axis of 31 seeds, 20000–20030): yaw biases at most
0.16 scatter, s.e./scatter 0.93–1.42, scatter 0.18–0.93 of tdoe's; pitch
biases at most 0.52 scatter, s.e./scatter 0.64–0.86 (bounds up to 1.5
times optimistic), scatter 0.27–1.07 of tdoe's; the mode's rms comes out
as the rig's (0.02 deg pitch, 0.01 deg yaw).  The cost: the rig's
attitudes come from the IMU's complementary filter, whose slow error fem
explains as process noise; with the vibration modelled too, the attitude's
white measurement noise goes to its floor and the relaxation converges
slowly (pitch 35 s per fit on a loaded machine; 7 of 28 pitch and 7 of 28
yaw fits stop at ``max_relax``, left out above; with white attitudes
6–10 s, all converged).  Roll is different: with turbulence fem's ``l_p``
is −2.67 against −3.73 (1.7–1.9 scatters, 22 seeds) with or without the
mode, and also with an ideal IMU (2.6 scatters, 15 seeds) — the roll gust,
not the sensors, not resolved here; without turbulence the mode cuts fem's
``l_p`` scatter 3.4-fold (bias −1.0 scatter, 19 seeds).

*The biases shared with output error* in the earlier runs (pitch ``m_w``,
``m_eta``; yaw ``n_v``, ``n_zeta``; roll ``l_xi``; ``V_T``) come from the
rough rig's model error, not from the sensors: switching the rig's sources
off one at a time (tdoe, 16–20 seeds each; ``run --config``) without the
friction and stiffness of :data:`sidlib.rig.ROUGH_RIG`, every estimate of
every axis is within 0.7 scatter of the truth with the vibration off, with
ideal gyros (no scale factor or bias, no compatibility check), with white
attitudes instead of the complementary filter, and with all of these;
adding the friction gives ``n_r`` −1.8 and ``m_q`` −0.7 scatters, the
stiffness nonlinearity ``n_v`` +5.3 and ``m_w`` −1.5 (all of the rough
rig).  The roll ``l_p`` scatter/s.e. of 3–9 with every method is the
coloured residual of the turbulence (tdoe's plain bounds 8 times too small,
its corrected ones 0.66 of the scatter); without turbulence it is still 6
(corrected bounds 1.04–1.07), from the IMU: with ideal gyros and white
attitudes the plain bounds match the scatter (1.02, 20 seeds) and the
scatter is five times smaller.  The servo is not a source (an unlimited
servo changes nothing: its limits do not bind).  So on rig data
give fem the structural mode; the issue-13 targets are met for the
coloured gust of the small-UAV case and of the pitch, yaw and roll models
(above), and on the virtual rig's records, within the seeds run, for fem
with the vibration state on yaw; on pitch its bounds are up to 1.5 times
optimistic, and roll with turbulence stays biased.

Only linear models (:class:`sidlib.models.LinearModel`: the rig models and
user models) are supported; an extended Kalman filter for a
:class:`~sidlib.estimation.NonlinearModel` is not implemented and is refused.

References
----------
Jategaonkar, R. V., *Flight Vehicle System Identification: A Time-Domain
Methodology*, 2nd ed., AIAA, 2015, ch. 5 (filter error method, sec. 5.6
relaxation and F–R compensation).  Maine, R. E. and Iliff, K. W., *Application
of Parameter Estimation to Aircraft Stability and Control: The Output-Error
Approach*, NASA RP-1168, 1986 (ch. 8, process noise).  Ljung, L., *System
Identification*, 2nd ed., 1999, ch. 7 (prediction-error methods).

Examples
--------
A first-order roll-rate model with process noise (gusts), fitted to noisy
simulated data; the process-noise intensity is estimated with the rest:

>>> import numpy as np
>>> import sidlib as sid
>>> from sidlib.estimation import fem
>>> def build(p):
...     return [[p["L_p"]]], [[p["L_xi"]]], [[1.0]], [[0.0]]
>>> model = sid.models.LinearModel("roll_rate", ["p"], ["xi"], ["p"],
...     [sid.models.Parameter("L_p", -2.0), sid.models.Parameter("L_xi", 5.0)], build)
>>> rng = np.random.default_rng(0)
>>> dt, N = 0.01, 2000
>>> t = np.arange(N) * dt
>>> xi = 0.1 * np.sign(np.sin(2 * np.pi * 0.4 * t))
>>> a = np.exp(-3.0 * dt)                      # truth L_p = -3, L_xi = 8, f_p = 0.1
>>> x = np.zeros(N)
>>> for k in range(N - 1):
...     x[k + 1] = a * x[k] + 8.0 * (1 - a) / 3.0 * xi[k] + 0.1 * np.sqrt((1 - a * a) / 6.0) * rng.normal()
>>> z = x + rng.normal(0.0, 0.01, N)
>>> r = fem(t, xi[None], z[None], model, hold="zoh")
>>> r.params.round(1).to_dict()
{'L_p': -2.9, 'L_xi': 8.4, 'f_p': 0.1}
>>> bool(((r.params - [-3.0, 8.0, 0.1]).abs() < 2 * r.std_errors).all())
True
"""

from __future__ import annotations

import dataclasses
import functools
import warnings

import numpy as np

from .. import mle
from .._threads import single_blas_thread
from ..exceptions import ConvergenceWarning, EstimationError, FitWarning, IdentifiabilityWarning
from ..models import (LinearModel, Parameter, delay_inputs, discretise, discretise_noise,
                      propagate, scipy_expm)
from .common import ParamMap, as_record, build_result, start_mapping, trim_mask
from .._lazy import lazy_module

# imported on first use: ``sidlib estimate`` never needs them (issue 12)
pd = lazy_module("pandas")
scipy = lazy_module("scipy", "scipy.linalg")

__all__ = ["fem"]

_HOLDS = ("foh", "zoh")
#: After the relaxation has converged (``tol``, ``relax_tol``), polishing cycles of at
#: most ``_POLISH_ITER`` Gauss–Newton steps (relative cost change ``_POLISH_TOL``) and
#: an F–R compensation continue until a cycle moves the parameters and ``R`` by less
#: than ``_PIN_STEP`` relative (or less than ``_FLOOR_STEP`` and no longer shrinking:
#: the rounding floor of the finite-difference sensitivities), at most ``_MAX_POLISH`` cycles: the result is then the
#: optimum itself, not the point the stopping rule happened to reach (which differed
#: by up to ~1e-4 with the path).  The alternation converges linearly, so one Newton
#: step per cycle is enough, with an Aitken jump every third cycle.
_POLISH_TOL = 1e-10
_POLISH_ITER = 1
_PIN_STEP = 1e-8
_FLOOR_STEP = 1e-6
_MAX_POLISH = 30


def _noise_covariances(A, Gf, dt):
    """Discrete process-noise covariances Qd (nb, n, n) of ``x' = A x + Gf w``.

    By :func:`sidlib.models.discretise_noise` (its Cholesky factor), all
    parameter sets in one batch, with a floor column ``1e-6`` of the noise
    scale on every state so that a distribution with an intensity at zero
    (a singular ``Qd``) still has a factor; it changes ``Qd`` by 1e-12
    relative.
    """
    nb, n, _ = Gf.shape
    floor = 1e-6 * np.maximum(np.abs(Gf).max(axis=(1, 2), initial=0.0), 1e-6)   # no columns: process_noise=[]
    Gx = np.concatenate([Gf, floor[:, None, None] * np.eye(n)], axis=2)
    try:
        _, Lq = discretise_noise(A, Gx, dt)
    except np.linalg.LinAlgError:
        # a member whose Qd is lost to rounding (a far unstable parameter set: e^{A dt}
        # huge) has no factor; it is NaN, as a member without a stabilising filter is
        Lq = np.full((nb, n, n), np.nan)
        for b in range(nb):
            try:
                Lq[b] = discretise_noise(A[b], Gx[b], dt)[1]
            except np.linalg.LinAlgError:
                pass
    return Lq @ np.swapaxes(Lq, 1, 2)


def _solve_or_nan(W, X):
    """``W⁻¹ X`` for a batch (nb, n, n); members whose ``W`` is singular are NaN."""
    try:
        return np.linalg.solve(W, X)
    except np.linalg.LinAlgError:
        out = np.full(np.broadcast_shapes(W.shape, X.shape), np.nan)
        for b in range(W.shape[0]):
            try:
                out[b] = np.linalg.solve(W[b], X[b])
            except np.linalg.LinAlgError:
                pass
        return out


def _filter_dare(Phi, C, Q, R, *, max_iter=64, rtol=1e-14):
    """Stabilising solutions P (nb, n, n) of the filter Riccati equations, all at once.

    ``P = Φ P Φᵀ − Φ P Cᵀ (C P Cᵀ + R)⁻¹ C P Φᵀ + Q`` by the structure-preserving
    doubling algorithm (Chu, Fan, Lin & Wang 2004; quadratic convergence, a
    few batched n×n products per step).  Written by hand because
    :func:`scipy.linalg.solve_discrete_are` solves one equation at a time
    (a generalised Schur form each, ~4 ms; fem needs 2·n_p + 1 per
    iteration); it gives the same ``P`` to rounding.  Members that do not
    converge, or whose predictor ``Φ (I − K C)`` is not stable (no
    stabilising solution), are NaN.
    """
    nb, n, _ = Phi.shape
    eye = np.eye(n)
    Ak = np.array(np.swapaxes(Phi, 1, 2))                       # control form: A = Φᵀ, B = Cᵀ
    Gk = np.swapaxes(C, 1, 2) @ np.linalg.solve(R, C)
    Hk = np.array(Q)
    done = np.zeros(nb, bool)
    for _ in range(max_iter):
        W = eye + Gk @ Hk
        WiA = _solve_or_nan(W, Ak)
        WiG = _solve_or_nan(W, Gk)
        At = np.swapaxes(Ak, 1, 2)
        H1 = Hk + At @ Hk @ WiA
        Gk = Gk + Ak @ WiG @ At
        Ak = Ak @ WiA
        change = np.abs(H1 - Hk).max(axis=(1, 2))
        Hk = 0.5 * (H1 + np.swapaxes(H1, 1, 2))
        done = change <= rtol * np.abs(Hk).max(axis=(1, 2))
        if np.all(done | ~np.isfinite(change)):
            break
    Hk[~done] = np.nan
    return Hk


def _noise_columns(model, process_noise):
    """Distribution columns (n, q) of the process noise and their names."""
    states = list(model.states)
    n = len(states)
    if process_noise is None:
        process_noise = states
    if isinstance(process_noise, dict):
        cols, names = [], []
        for k, col in process_noise.items():
            c = np.asarray(col, float).ravel()
            if c.size != n or not np.all(np.isfinite(c)) or not np.any(c):
                raise EstimationError(f"process_noise[{k!r}] must be a nonzero column of "
                                      f"{n} finite values (one per state {states})")
            cols.append(c)
            names.append(str(k))
        return np.array(cols).T, names
    names = list(process_noise)
    bad = [s for s in names if s not in states]
    if bad:
        raise EstimationError(f"process_noise: {bad} are not states of {model.name} ({states}); "
                              "give state names, or a dict gust name -> column")
    G = np.zeros((n, len(names)))
    for j, s in enumerate(names):
        G[states.index(s), j] = 1.0
    return G, names


@dataclasses.dataclass(frozen=True)
class _Gust:
    """One shaping-filter state: ``w_g' = −w_g/τ + f_g e`` entering ``x'`` by a column."""

    name: str
    terms: tuple          # ((row index or None for every row, like index, sign), ...)
    fixed: object         # fixed column (n,) or None
    tau_s: float
    estimate_tau: bool
    unit: str

    def column(self, A):
        """Entry columns (nb, n) for the state matrices A (nb, n, n)."""
        if self.fixed is not None:
            return np.broadcast_to(self.fixed, A.shape[:2]).copy()
        col = np.zeros(A.shape[:2])
        for row, like, sign in self.terms:
            if row is None:
                col += sign * A[:, :, like]
            else:
                col[:, row] += sign * A[:, row, like]
        return col


def _state_ref(states, ref, where):
    """(index, sign) of a state named ``ref`` or ``-ref``."""
    sign = -1.0 if ref.startswith("-") else 1.0
    key = ref[1:] if ref.startswith("-") else ref
    if key not in states:
        raise EstimationError(f"{where}: {key!r} is not a state of the model ({states})")
    return states.index(key), sign


def _gust_states(model, gust_state):
    """Parse ``gust_state`` (see :func:`fem`) into :class:`_Gust` records."""
    if not gust_state:
        return []
    if not isinstance(gust_state, dict):
        raise EstimationError("gust_state must be a mapping gust name -> {'enters': ..., "
                              "'tau_s': ...}")
    states = list(model.states)
    n = len(states)
    out = []
    for name, spec in gust_state.items():
        where = f"gust_state[{name!r}]"
        if not isinstance(spec, dict) or "enters" not in spec or "tau_s" not in spec:
            raise EstimationError(f"{where} must be a mapping with 'enters' and 'tau_s'")
        unknown = set(spec) - {"enters", "tau_s", "estimate_tau", "unit"}
        if unknown:
            raise EstimationError(f"{where}: unknown keys {sorted(unknown)}")
        tau = float(spec["tau_s"])
        if not np.isfinite(tau) or tau <= 0:
            raise EstimationError(f"{where}['tau_s'] must be a positive time in s, got {tau}")
        enters, terms, fixed = spec["enters"], (), None
        if isinstance(enters, str):
            j, sg = _state_ref(states, enters, where)
            terms = ((None, j, sg),)
        elif isinstance(enters, dict):
            terms = tuple((_state_ref(states, row, where)[0],) + _state_ref(states, like, where)
                          for row, like in enters.items())
        else:
            fixed = np.asarray(enters, float).ravel()
            if fixed.size != n or not np.all(np.isfinite(fixed)) or not np.any(fixed):
                raise EstimationError(f"{where}['enters'] must be a state name, a mapping "
                                      f"row state -> state, or a nonzero column of {n} values")
        if str(name) in states:
            raise EstimationError(f"{where}: the gust name must differ from the states {states}")
        out.append(_Gust(str(name), terms, fixed, tau, bool(spec.get("estimate_tau", False)),
                         str(spec.get("unit", "gust unit"))))
    return out


# ---------------------------------------------------------------------------
# Structural vibration as output-disturbance states (``vibration_state``)
# ---------------------------------------------------------------------------

_VIB_KEYS = {"frequency_hz", "damping", "outputs", "estimate_frequency", "estimate_damping",
             "name"}
_VIB_ROLES = ("angle", "rate")


@dataclasses.dataclass(frozen=True)
class _Vibration:
    """A noise-driven structural mode adding to outputs: ``a'' + 2ζω a' + ω² a = f e``."""

    name: str
    frequency_hz: float
    damping: float
    outputs: tuple        # ((output index, 0 for the angle / 1 for the rate), ...)
    estimate_frequency: bool
    estimate_damping: bool

    @property
    def states(self):
        """Names of its two states (angle, rad; rate, rad/s)."""
        return (f"{self.name}_angle", f"{self.name}_rate")

    @property
    def params(self):
        """Names of its frequency (Hz) and damping-ratio parameters."""
        return (f"freq_{self.name}", f"zeta_{self.name}")


def _vibration_spec(model, spec, dt):
    """Parse ``vibration_state`` (see :func:`fem`) into a :class:`_Vibration`, or None."""
    if spec is None:
        return None
    where = "vibration_state"
    if not isinstance(spec, dict):
        raise EstimationError(f"{where} must be a mapping with 'frequency_hz', 'damping' and "
                              "'outputs' (e.g. sidlib.rig.vibration_state('pitch'))")
    missing = [k for k in ("frequency_hz", "damping", "outputs") if k not in spec]
    if missing:
        raise EstimationError(f"{where}: missing keys {missing}")
    unknown = set(spec) - _VIB_KEYS
    if unknown:
        raise EstimationError(f"{where}: unknown keys {sorted(unknown)}; allowed "
                              f"{sorted(_VIB_KEYS)}")
    try:
        f_hz, zeta = float(spec["frequency_hz"]), float(spec["damping"])
    except (TypeError, ValueError):
        raise EstimationError(f"{where}: 'frequency_hz' and 'damping' must be numbers") from None
    nyq = 0.5 / dt
    if not (np.isfinite(f_hz) and 0.0 < f_hz < nyq):
        raise EstimationError(f"{where}['frequency_hz'] must be between 0 and the Nyquist "
                              f"frequency {nyq:g} Hz of the record, got {f_hz}")
    if not (np.isfinite(zeta) and 0.0 < zeta < 1.0):
        raise EstimationError(f"{where}['damping'] must be a damping ratio in (0, 1), got {zeta}")
    outs = spec["outputs"]
    if not isinstance(outs, dict) or not outs:
        raise EstimationError(f"{where}['outputs'] must be a non-empty mapping output -> "
                              f"'angle' or 'rate', e.g. {{'theta': 'angle', 'q': 'rate'}}")
    rows = []
    for o, role in outs.items():
        if o not in model.outputs:
            raise EstimationError(f"{where}['outputs']: {o!r} is not an output of "
                                  f"{model.name} ({list(model.outputs)})")
        if role not in _VIB_ROLES:
            raise EstimationError(f"{where}['outputs'][{o!r}] must be 'angle' or 'rate', "
                                  f"got {role!r}")
        rows.append((list(model.outputs).index(o), _VIB_ROLES.index(role)))
    name = str(spec.get("name", "vib"))
    vib = _Vibration(name, f_hz, zeta, tuple(rows), bool(spec.get("estimate_frequency", False)),
                     bool(spec.get("estimate_damping", False)))
    clash = set(vib.states + vib.params) & (set(model.states) | set(model.param_names))
    if clash or name in model.states:
        raise EstimationError(f"{where}: the name {name!r} clashes with the model's states or "
                              f"parameters ({sorted(clash) or name})")
    return vib


def _vibration_build(build, vib, n_out, p):
    """Matrices of the model with the vibration's two states appended (``LinearModel.build``)."""
    A, B, C, D = (np.atleast_2d(np.asarray(m, float)) for m in build(p))
    n = A.shape[0]
    w = 2.0 * np.pi * p[vib.params[0]]
    Aa = np.zeros((n + 2, n + 2))
    Aa[:n, :n] = A
    Aa[n:, n:] = [[0.0, 1.0], [-w * w, -2.0 * p[vib.params[1]] * w]]
    Ca = np.zeros((n_out, n + 2))
    Ca[:, :n] = C
    for row, role in vib.outputs:
        Ca[row, n + role] = 1.0
    return Aa, np.vstack([B, np.zeros((2, B.shape[1]))]), Ca, D


def _with_vibration(model, vib, dt):
    """The model augmented by the vibration states (unmeasured, driven by process noise)."""
    extra = [Parameter(vib.params[0], vib.frequency_hz, free=vib.estimate_frequency,
                       bounds=(0.05 * vib.frequency_hz, 0.5 / dt), unit="Hz",
                       description=f"natural frequency of the structural mode {vib.name}"),
             Parameter(vib.params[1], vib.damping, free=vib.estimate_damping,
                       bounds=(1e-4, 0.99), unit="",
                       description=f"damping ratio of the structural mode {vib.name}")]
    return LinearModel(
        model.name, list(model.states) + list(vib.states), model.inputs, model.outputs,
        list(model.params) + extra,
        functools.partial(_vibration_build, model.build, vib, len(model.outputs)),
        delays=model.delays, input_units=model.input_units,
        state_units=dict(model.state_units, **{vib.states[0]: "rad", vib.states[1]: "rad/s"}),
        output_units=model.output_units, description=model.description)


def _add_vibration(model, vib, dt, *, process_noise, free, x0, shaping, units):
    """Augment fem's arguments by the vibration states (unchanged without ``vib``).

    The process noise becomes a mapping (names -> columns of the augmented
    model) with one more intensity ``f_<name>`` driving the mode's rate
    state; fixed gust columns and ``x0`` are padded with zeros; an estimated
    frequency or damping joins ``free``; the intensity's unit joins ``units``.
    """
    if vib is None:
        return model, process_noise, free, x0, shaping, units
    n = len(model.states)
    G, names = _noise_columns(model, process_noise)      # parsed and checked on the model
    cols = {k: np.concatenate([G[:, j], np.zeros(2)]) for j, k in enumerate(names)}
    if vib.name in cols:
        raise EstimationError(f"vibration_state: the name {vib.name!r} is already a "
                              "process-noise name")
    cols[vib.name] = np.eye(n + 2)[n + 1]
    aug = _with_vibration(model, vib, dt)
    if free is not None:
        free = list(free) + [k for k, on in zip(vib.params, (vib.estimate_frequency,
                                                            vib.estimate_damping)) if on]
    if x0 is not None:
        x0 = np.concatenate([np.asarray(x0, float).ravel(), np.zeros(2)])
    shaping = [dataclasses.replace(g, fixed=np.concatenate([g.fixed, np.zeros(2)]))
               if g.fixed is not None else g for g in shaping]
    units = {f"f_{vib.name}": "rad/s/√s", **dict(units or {})}
    return aug, cols, free, x0, shaping, units


def _vibration_start(prob, f0, vib):
    """Starting intensity of the vibration from the record (heuristic).

    The rms ``σ_r`` of the mode's rate in the band 0.7–1.3 of its frequency
    (from a rate output, or ω times an angle output; periodogram by
    :func:`numpy.fft.rfft`), as the intensity of a resonator of that rate
    rms, ``f = σ_r √(4 ζ ω)``; half of it, since the band also holds noise.
    """
    if vib is None:
        return f0
    Z = prob.Z
    N = Z.shape[1]
    freq = np.fft.rfftfreq(N, prob.dt)
    band = (freq > 0.7 * vib.frequency_hz) & (freq < 1.3 * vib.frequency_hz)
    w = 2.0 * np.pi * vib.frequency_hz
    sig = []
    for row, role in vib.outputs:
        spec = np.fft.rfft(Z[row] - Z[row].mean())
        rms = np.sqrt(2.0 * np.sum(np.abs(spec[band]) ** 2)) / N
        sig.append(rms * (w if role == 0 else 1.0))
    f0 = np.array(f0, float)
    f0[prob.f_names.index(f"f_{vib.name}")] = 0.5 * max(min(sig), 1e-9) * np.sqrt(
        4.0 * vib.damping * w)
    return f0


def _vibration_info(vib, prob, th):
    """``info["vibration_states"]``: frequency, damping, rms of angle and rate."""
    if vib is None:
        return {}
    p = prob.pm.values(th[:prob.n_model])
    f_hz, zeta = float(p[vib.params[0]]), float(p[vib.params[1]])
    f = float(th[prob.n_model + prob.f_names.index(f"f_{vib.name}")])
    w = 2.0 * np.pi * f_hz
    return {vib.name: {"frequency_hz": f_hz, "damping": zeta,
                       "rms_angle_rad": f / np.sqrt(4.0 * zeta * w ** 3),
                       "rms_rate_rad_s": f / np.sqrt(4.0 * zeta * w),
                       "outputs": {prob.pm.model.outputs[r]: _VIB_ROLES[k]
                                   for r, k in vib.outputs}}}


class _FilterProblem:
    """Innovations of the steady-state Kalman filter, batched over parameter sets."""

    def __init__(self, model, t, U, Z, free, G, gust_names, *, x0, bias, hold, gusts=()):
        self.t, self.U, self.Z, self.hold = t, U, Z, hold
        self.dt = float(t[1] - t[0])
        self.pm = ParamMap(model, free)
        self.n_x = len(model.states)
        self.gusts = list(gusts)
        ng = len(self.gusts)
        # white noise (columns G) on the model's states, unit white noise on each gust state
        self.G = np.block([[G, np.zeros((self.n_x, ng))],
                           [np.zeros((ng, G.shape[1])), np.eye(ng)]])
        self.f_names = [f"f_{g}" for g in gust_names] + [f"f_{g.name}" for g in self.gusts]
        self.bias_idx = []
        for o in bias:
            if o not in model.outputs:
                raise EstimationError(f"bias: {o!r} is not an output of {model.name} "
                                      f"({list(model.outputs)})")
            self.bias_idx.append(list(model.outputs).index(o))
        self.n_model = len(self.pm.names)
        self.n_f = len(self.f_names)
        self.tau_names = [f"tau_{g.name}" for g in self.gusts if g.estimate_tau]
        self.names = (self.pm.names + self.f_names + [f"bias_{o}" for o in bias]
                      + self.tau_names)
        self.n_tau0 = len(self.names) - len(self.tau_names)
        x0 = np.zeros(self.n_x) if x0 is None else np.asarray(x0, float).ravel()
        self.x0 = np.concatenate([x0, np.zeros(ng)])
        self.R = None          # measurement-noise variances (r,), set by the relaxation
        self.Linv = None       # inverse Cholesky factor of the weighting B̂

    def bounds(self):
        lo = np.full(len(self.names), -np.inf)
        hi = np.full(len(self.names), np.inf)
        lo[:self.n_model], hi[:self.n_model] = self.pm.lower, self.pm.upper
        lo[self.n_model:self.n_model + self.n_f] = 0.0
        lo[self.n_tau0:] = self.dt           # a correlation time below a sample is white noise
        return lo, hi

    def taus(self, thetas):
        """Correlation times (nb, n_gusts) of the gust states, s."""
        out = np.empty((thetas.shape[0], len(self.gusts)))
        k = self.n_tau0
        for j, g in enumerate(self.gusts):
            if g.estimate_tau:
                out[:, j] = thetas[:, k]
                k += 1
            else:
                out[:, j] = g.tau_s
        return out

    def matrices(self, thetas):
        """State-space matrices (nb, ...) of the model augmented by the gust states."""
        mats = [self.pm.matrices(th) for th in thetas[:, :self.n_model]]
        A, B, C, D = (np.stack([mm[k] for mm in mats]) for k in range(4))
        if not self.gusts:
            return A, B, C, D
        nb, n = A.shape[:2]
        ng = len(self.gusts)
        Aa = np.zeros((nb, n + ng, n + ng))
        Aa[:, :n, :n] = A
        for j, g in enumerate(self.gusts):
            Aa[:, :n, n + j] = g.column(A)
        idx = n + np.arange(ng)
        Aa[:, idx, idx] = -1.0 / self.taus(thetas)
        Ba = np.concatenate([B, np.zeros((nb, ng, B.shape[2]))], axis=1)
        Ca = np.concatenate([C, np.zeros((nb, C.shape[1], ng))], axis=2)
        return Aa, Ba, Ca, D

    def _steady_state(self, thetas):
        """The steady-state filter (nb, ...) at each parameter vector, without the record.

        Returns ``(C, D, Phi, G0, G1, P, K, Af, stable)``: the augmented output
        matrices, the discretised system, the a-priori covariance ``P`` of the
        Riccati equation, the gain ``K``, the filter's state matrix
        ``Af = Phi (I - K C)`` and which filters are stable.  Used alone where
        only ``P`` is needed (:meth:`gain_and_c`, every step of the F–R
        compensation): no pass over the record.
        """
        f = thetas[:, self.n_model:self.n_model + self.n_f]
        A, B, C, D = self.matrices(thetas)
        Gf = self.G[None, :, :] * f[:, None, :]
        # scipy's Pade expm (~1e-16), not the eigendecomposition (up to ~1e-12): the
        # sensitivities are finite differences (relative step 1e-5) through the Riccati
        # solution, and on the roll doublet fem's optimum sits at a rounding floor (a
        # 1e-15 change of the servo's deflections moves a standard error by 7e-7; this
        # exponential on the eigendecomposition too, by 1.5e-6).  The noise covariances
        # import scipy.linalg anyway (discretise_noise), so this costs no import.
        with scipy_expm():
            Phi, G0, G1 = discretise(A, B, self.dt, self.hold)
        Qd = _noise_covariances(A, Gf, self.dt)
        n = A.shape[1]
        Rm = np.diag(self.R)
        with np.errstate(all="ignore"):
            P = _filter_dare(Phi, C, Qd, Rm)
            CT = np.swapaxes(C, 1, 2)
            Bk = C @ P @ CT + Rm
            K = np.swapaxes(np.linalg.solve(Bk, C @ P), 1, 2)       # P Cᵀ B⁻¹ (B symmetric)
            Af = Phi @ (np.eye(n) - K @ C)
            stable = np.all(np.isfinite(Af), axis=(1, 2))
            stable[stable] = np.max(np.abs(np.linalg.eigvals(Af[stable])), axis=1) < 1.0
        return C, D, Phi, G0, G1, P, K, Af, stable

    def filters(self, thetas):
        """Innovations (nb, r, N) and the a-priori covariances P (nb, n, n)."""
        nb = thetas.shape[0]
        th_m = thetas[:, :self.n_model]
        C, D, Phi, G0, G1, P, K, Af, stable = self._steady_state(thetas)
        r, N = self.Z.shape
        Zb = np.repeat(self.Z[None], nb, axis=0)
        for i, o in enumerate(self.bias_idx):
            Zb[:, o] -= thetas[:, self.n_model + self.n_f + i, None]
        delays = [tuple(self.pm.delays(th)) for th in th_m]
        cache = {}
        Ud = np.stack([cache.setdefault(d, delay_inputs(self.t, self.U, d)) for d in delays])
        zd = Zb - D @ Ud
        ok = np.flatnonzero(stable)
        W = (Phi[ok] @ K[ok] @ zd[ok, :, :-1] + G0[ok] @ Ud[ok, :, :-1]
             + G1[ok] @ Ud[ok, :, 1:])
        X = propagate(Af[ok], np.swapaxes(W, 1, 2), np.repeat(self.x0[None], ok.size, axis=0))
        out = np.full((nb, r, N), np.nan)
        out[ok] = zd[ok] - C[ok] @ np.swapaxes(X, 1, 2)
        P[~stable] = np.nan
        return out, P

    def residuals(self, thetas):
        """Whitened innovations L⁻¹ ν (unit weighting for :func:`sidlib.mle.minimize_ml`)."""
        nu, _ = self.filters(thetas)
        return np.einsum("ij,bjk->bik", self.Linv, nu)

    def gain_and_c(self, theta):
        """(C, P, K) of the filter at one parameter vector."""
        C, *_, P, _, _, stable = self._steady_state(theta[None, :])
        C, P = C[0], np.where(stable[0], P[0], np.nan)   # as filters gives it
        Bk = C @ P @ C.T + np.diag(self.R)
        return C, P, np.linalg.solve(Bk, C @ P).T


def _fr_compensation(prob, th, b_hat, *, iterations=20, rtol=1e-8):
    """Update R from the innovations, with F scaled along (the F–R compensation).

    Repeats ``R_i ← R_i b̂_i / B_ii`` with ``B = C P Cᵀ + R`` the model's
    innovation covariance and scales each intensity by the root of the mean
    ratio of the channels that see its state,
    ``f_j ← f_j √(Σ_i C_ij² ρ_i / Σ_i C_ij²)``, ``ρ_i = b̂_i / B_ii``, until
    ``diag B = b̂``.  Scaling ``Q`` and ``R`` together leaves the Kalman gain
    unchanged (exactly so for one output), so this step matches the noise
    level without undoing the Gauss–Newton step's gain; updating ``R`` alone
    oscillates when the process noise dominates (Jategaonkar 2015, sec. 5.6).

    Returns
    -------
    th : ndarray
        Parameters with the intensities compensated.
    change : float
        Largest relative change of R.
    floored : ndarray of bool (r,)
        Channels whose R sits at its floor ``1e-3 b̂`` (the process noise
        alone explains their innovations).
    """
    th = th.copy()
    R0 = prob.R.copy()
    sl = slice(prob.n_model, prob.n_model + prob.n_f)
    for _ in range(iterations):
        C, P, _ = prob.gain_and_c(th)
        rho = b_hat / (np.diag(C @ P @ C.T) + prob.R)
        prob.R = np.maximum(prob.R * rho, 1e-3 * b_hat)
        c2 = C ** 2                                          # (r, n)
        w = c2.sum(axis=0)
        state = np.where(w > 0, (c2 * rho[:, None]).sum(axis=0) / np.where(w > 0, w, 1.0),
                         float(np.mean(rho)))               # per state
        g = np.abs(prob.G)
        th[sl] = th[sl] * np.sqrt((g * state[:, None]).sum(axis=0) / g.sum(axis=0))
        if np.max(np.abs(rho - 1.0)) < rtol:
            break
    floored = prob.R <= 1e-3 * b_hat * (1 + 1e-9)
    return th, float(np.max(np.abs(prob.R - R0) / R0)), floored


#: Predicted shift of a model parameter (standard errors) from estimated output biases
#: beyond which a significant trim offset is reported.
OFFSET_SHIFT = 1.0
#: Standard normal quantile of the offset test's level (0.999, one-sided on a χ²).
_OFFSET_Z = 3.090


def _offset_test(prob, th, v_w, dv, names, n_trim):
    """Score test for a constant offset on the outputs that have no estimated bias.

    The innovations are affine in the measurements, so the sensitivity of
    the whitened innovations to a bias ``b_i`` subtracted from output ``i``
    is minus the filter's response to a unit step on that channel (one
    filter pass each).  With ``J = [∂v/∂θ, ∂v/∂b]`` at the estimate, the
    Gauss–Newton step ``Δ = −(JᵀJ)⁻¹ Jᵀ v`` gives the biases and the shift
    of the parameters they would bring, and ``vᵀ J (JᵀJ)⁻¹ Jᵀ v`` is the
    score statistic, χ² with one degree of freedom per tested output when
    there is no offset (level 0.999 by the Wilson–Hilferty quantile).

    Returns
    -------
    dict
        ``statistic``, ``threshold``, ``offsets`` (output -> offset, output
        unit), ``shift`` (parameter -> predicted change in standard errors),
        ``samples`` and ``note`` (None unless the offset is significant and
        moves a model parameter by more than :data:`OFFSET_SHIFT` standard
        errors).
    """
    outputs = list(prob.pm.model.outputs)
    tested = [i for i in range(len(outputs)) if i not in prob.bias_idx]
    out = {"statistic": 0.0, "threshold": np.inf, "offsets": {}, "shift": {},
           "samples": n_trim, "note": None}
    if not tested:
        return out
    Z0 = prob.Z
    # the innovations at the estimate, from the fit's whitened ones (v_w = L⁻¹ ν): one
    # filter pass fewer than filtering the record again (a third of the test's cost)
    base = np.linalg.solve(prob.Linv, v_w)
    cols = []
    try:
        for i in tested:
            prob.Z = Z0.copy()
            prob.Z[i] += 1.0
            cols.append(-(prob.Linv @ (prob.filters(th[None])[0][0] - base)))
    finally:
        prob.Z = Z0
    Jm = np.concatenate([dv, np.stack(cols, axis=2)], axis=2)
    g = np.einsum("ik,ikj->j", v_w, Jm)
    M = np.einsum("ikj,ikl->jl", Jm, Jm)
    try:
        step = -np.linalg.solve(M, g)
    except np.linalg.LinAlgError:
        return out
    k = len(tested)
    stat = float(-g @ step)
    thr = k * (1.0 - 2.0 / (9.0 * k) + _OFFSET_Z * np.sqrt(2.0 / (9.0 * k))) ** 3
    se = np.sqrt(np.diag(np.linalg.inv(M))[:dv.shape[2]])
    n_model = prob.n_model
    shift = {nm: float(step[j] / se[j]) for j, nm in enumerate(names) if j < n_model}
    out.update(statistic=stat, threshold=float(thr), shift=shift,
               offsets={outputs[i]: float(b) for i, b in zip(tested, step[dv.shape[2]:])})
    worst = sorted(shift, key=lambda nm: -abs(shift[nm]))[:3]
    if stat > thr and worst and abs(shift[worst[0]]) > OFFSET_SHIFT:
        out["note"] = (
            f"the outputs carry a constant offset that the process noise cannot explain "
            f"(the trim's mean, {n_trim} samples before the input, subtracted from every "
            f"sample: a gust during the trim, or a sensor bias; score test {stat:.0f} > "
            f"{thr:.1f}; offsets "
            + ", ".join(f"{o} {b:+.3g}" for o, b in out["offsets"].items())
            + "): estimated output biases would move "
            + ", ".join(f"{nm} by {shift[nm]:+.1f} std_error" for nm in worst
                        if abs(shift[nm]) > OFFSET_SHIFT)
            + "; these estimates and bounds do not hold: refit with output biases (bias="
            + repr([outputs[i] for i in tested]) + ", --bias "
            + " ".join(outputs[i] for i in tested) + ")")
    return out


def _noise_level(Z):
    """Measurement-noise variance per channel from second differences (white noise: var/6)."""
    s = np.var(np.diff(Z, n=2, axis=1), axis=1) / 6.0
    return np.maximum(s, 1e-12 * np.maximum(np.var(Z, axis=1), 1e-30))


def _start_intensities(prob, th):
    """Starting process-noise intensities (heuristic).

    White noise on a state: a tenth of the state's excursion per √(0.5 s).
    A gust state: a gust of rms a tenth of the one that would move a state it
    enters by its excursion within the correlation time, as an intensity
    ``σ √(2/τ)``.
    """
    th_model = th[:prob.n_model]
    try:
        _, X = prob.pm.fitted_model(th_model).simulate(prob.t, prob.U, return_states=True)
        scale = np.std(X, axis=1)
    except Exception:  # noqa: BLE001 - an unstable start diverges; fall back to the data
        scale = np.full(prob.n_x, np.nan)
    if not np.all(np.isfinite(scale)) or np.max(scale) > 1e3 * max(np.max(np.abs(prob.Z)), 1e-12):
        C = prob.pm.matrices(th_model)[2]
        zs = np.std(prob.Z, axis=1)
        scale = np.abs(np.linalg.pinv(C)) @ zs
    scale = np.maximum(scale, 1e-6)
    nw = prob.G.shape[1] - len(prob.gusts)
    col = np.abs(prob.G[:prob.n_x, :nw]) * scale[:, None]
    f0 = list(0.1 * np.sqrt(2.0) * np.max(col, axis=0)) if nw else []
    if prob.gusts:
        A = prob.matrices(th[None])[0][0]
        taus = prob.taus(th[None])[0]
        for j in range(len(prob.gusts)):
            c = np.abs(A[:prob.n_x, prob.n_x + j])
            hit = c > 0
            sg = np.min(scale[hit] / (c[hit] * taus[j])) if np.any(hit) else 1.0
            f0.append(0.1 * sg * np.sqrt(2.0 / taus[j]))
    return np.asarray(f0, float)


@single_blas_thread
def fem(t_s, u, z, model, *, start=None, free=None, process_noise=None, gust_state=None,
        vibration_state=None, x0=None, bias=(), hold="foh", tol=1e-6, max_iter=50, relax_tol=1e-3, max_relax=30, colored=True,
        on_singular="raise", name="", model_name=None, units=None, reference=None,
        fd_step=1e-5, warn=True, trim=None):
    """Filter-error estimation: output error with a steady-state Kalman filter.

    Parameters
    ----------
    t_s : array_like, shape (N,), s
        Uniform sample times.
    u : array_like, shape (n_inputs, N)
        Inputs in SI units (rad for surfaces), in the model's input order.
    z : array_like, shape (n_outputs, N)
        Measured outputs in SI units, in the model's output order.
    model : sidlib.models.LinearModel
        The model (rig model or user model); nominal values start the fit.
    start : mapping or EstimationResult, optional
        Starting values by name: model parameters, ``f_<name>`` intensities
        (state unit per √s), ``bias_<output>``.  Intensities not given start
        at a tenth of the state's excursion per √(0.5 s).
    free : list of str, optional
        Model parameters to estimate (default the model's free ones).
    process_noise : list of str or dict, optional
        Where the process noise enters: state names, one intensity
        ``f_<state>`` each (default: every state); or a mapping gust name ->
        distribution column (n_states values, state unit/s per unit gust),
        one intensity ``f_<gust>`` each.  An empty list gives output error.
        Default: every state, or none when ``gust_state`` is given.
    gust_state : dict, optional
        Coloured (first-order Gauss–Markov) gusts as extra states of the
        filter (shaping filters): gust name -> mapping with ``"tau_s"``
        (correlation time τ, s; the starting value when estimated),
        ``"enters"`` and optionally ``"estimate_tau"`` (bool, default False:
        τ known; True estimates ``tau_<name>``, s) and ``"unit"`` (of the
        gust, e.g. "m/s").  ``w_g' = −w_g/τ + f_<name> e`` with ``e`` unit
        white noise; ``f_<name>`` (gust unit per √s, rms ``f √(τ/2)``) is
        estimated as a process-noise intensity.  ``"enters"`` says how the
        gust enters ``x'``: a state name (``"w"``: like that state, the
        column ``A[:, w]`` at the current parameters, the air-velocity gust
        of flight mechanics; ``"-p"`` with the opposite sign), a mapping row
        state -> state (``{"q": "w"}``: only ``q' += A[q, w] w_g``), or a
        fixed column of n_states values (state unit/s per gust unit).
        :func:`sidlib.rig.gust_state` gives the virtual rig's.
    vibration_state : dict, optional
        A lightly damped structural mode (the rig's 8 Hz vibration, Fig. 6)
        as a coloured *output* disturbance: two unmeasured states, angle
        ``a`` (rad) and rate ``a'`` (rad/s), of a resonator
        ``a'' + 2 ζ ω a' + ω² a = f_<name> e`` (``e`` unit white noise,
        ``ω = 2π frequency_hz``) whose angle adds to attitude outputs and
        whose rate adds to rate outputs.  Keys: ``"frequency_hz"`` (Hz, read
        off the spectrum of the record; the starting value when estimated),
        ``"damping"`` (ratio ζ, 0–1), ``"outputs"`` (output -> ``"angle"`` or
        ``"rate"``, e.g. ``{"theta": "angle", "q": "rate"}``), optionally
        ``"estimate_frequency"``, ``"estimate_damping"`` (bool, default
        False; True estimates ``freq_<name>``, Hz, or ``zeta_<name>``) and
        ``"name"`` (default ``"vib"``).  The intensity ``f_<name>``
        (rad/s per √s; rms angle ``f/√(4ζω³)``) is estimated as a
        process-noise intensity, in addition to ``process_noise``.
        :func:`sidlib.rig.vibration_state` gives the virtual rig's.
    x0 : array_like, shape (n_states,), optional
        Initial state of the filter (SI), default zeros.
    bias : sequence of str
        Outputs given an estimated constant bias ``bias_<output>``.
    trim : array_like of bool, shape (N,), optional
        The samples whose mean was subtracted from the outputs (the trim
        before the input; :func:`sidlib.estimate` passes it).  Under process
        noise that mean carries the disturbance of those samples, a constant
        offset on the whole record which the filter cannot explain: the
        outputs without an estimated bias are then tested for it (a score
        test at the estimate, :func:`_offset_test`), and a warning names the
        offsets and how far estimated biases would move the parameters when
        they are significant and move a model parameter by more than
        ``OFFSET_SHIFT`` standard errors (``info["trim"]``;
        ``info["trim_offset_test"]`` holds the statistic).
    hold : {"foh", "zoh"}
        Input between samples: linearly interpolated (as :func:`tdoe`) or held.
    tol : float
        Relative cost change for convergence of the Gauss–Newton steps.
    max_iter : int
        Iteration limit of each Gauss–Newton stage.
    relax_tol : float
        Convergence of the relaxation: largest relative change of ``R``.
    max_relax : int
        Limit of relaxation cycles.
    colored : bool
        Also compute the coloured-residual correction of the bounds from
        the innovations (a diagnostic: near the plain bounds when the noise
        model is right).
    on_singular : {"raise", "warn"}
        Singular information matrix handling (see :func:`sidlib.mle.covariance`).
    name : str
        Name of the record.
    model_name : str, optional
        Name for the result (default ``model.name``).
    units : dict, optional
        Parameter units for the result.
    reference : dict, optional
        Reference values (e.g. ``{"truth": {...}}``) shown by ``summary()``.
    fd_step : float
        Relative finite-difference step of the sensitivities.
    warn : bool
        Warn when not converged.

    Returns
    -------
    sidlib.results.EstimationResult
        ``method="fem"``.  ``params`` holds the model parameters, the
        process-noise intensities ``f_*`` (unit: state unit per √s) and any
        biases; an intensity estimated at zero moves to ``fixed``.
        ``noise`` holds the measurement-noise variances ``R`` (by output,
        SI unit squared) and the process-noise intensities squared
        (``process_<name>``, state unit² per s).  ``residuals`` are the
        innovations, ``outputs`` the one-step predictions.  ``info`` has
        ``innovation_covariance``, ``kalman_gain``, ``state_covariance``,
        ``measurement_noise``, ``relaxation_cycles`` and ``gust_states``
        (name -> ``tau_s``, ``rms``, ``unit``) and ``vibration_states``
        (name -> ``frequency_hz``, ``damping``, ``rms_angle_rad``,
        ``rms_rate_rad_s``, ``outputs``); ``no_process_noise`` (a note) when
        every intensity ends at zero; with ``trim``, ``trim_samples``,
        ``trim_offset_test`` (the score statistic) and ``trim`` (a note) when
        the offset test warns.  With gust or vibration states the
        filter's matrices include them (after the model's states: the
        vibration's angle and rate, then the gusts), and so does the fitted
        model of a vibration state.

    Raises
    ------
    EstimationError
        For a nonlinear model (no extended Kalman filter), unknown names,
        inconsistent sizes, or a filter that cannot be formed at the start.
    IdentifiabilityError
        When the information matrix is singular at the solution.

    Notes
    -----
    See the module docstring for the method, the relaxation and the cost.
    """
    if not isinstance(model, LinearModel):
        raise EstimationError(
            f"fem supports linear models (sidlib.models.LinearModel) only; model "
            f"{getattr(model, 'name', model)!r} is {type(model).__name__}, and the extended "
            "Kalman filter for nonlinear models is not implemented: use method='tdoe'")
    if hold not in _HOLDS:
        raise EstimationError(f"hold must be one of {_HOLDS}, got {hold!r}")
    t, U, Z = as_record(t_s, u, z, model)
    n_trim = None if trim is None else int(trim_mask(trim, t).sum())
    free = list(model.free_names if free is None else free)
    shaping = _gust_states(model, gust_state)
    if shaping and process_noise is None:
        process_noise = []          # the gust states carry the process noise
    vib = _vibration_spec(model, vibration_state, float(t[1] - t[0]))
    model, process_noise, free, x0, shaping, units = _add_vibration(
        model, vib, float(t[1] - t[0]), process_noise=process_noise, free=free, x0=x0,
        shaping=shaping, units=units)
    G, white = _noise_columns(model, process_noise)
    prob = _FilterProblem(model, t, U, Z, free, G, white, x0=x0, bias=tuple(bias), hold=hold,
                          gusts=shaping)
    sm = start_mapping(start)
    th = np.zeros(len(prob.names))
    th[:prob.n_model] = prob.pm.start(start)
    for j, k in enumerate(prob.tau_names):
        g = [g for g in shaping if f"tau_{g.name}" == k][0]
        th[prob.n_tau0 + j] = sm.get(k, g.tau_s)
    f0 = _vibration_start(prob, _start_intensities(prob, th), vib)
    for j, k in enumerate(prob.f_names):
        th[prob.n_model + j] = sm.get(k, f0[j])
    for i, o in enumerate(bias):
        th[prob.n_model + prob.n_f + i] = sm.get(f"bias_{o}", 0.0)
    lo, hi = prob.bounds()
    th = np.minimum(np.maximum(th, lo), hi)
    typ = np.maximum(np.abs(th), 1e-2)
    typ[prob.n_model:prob.n_model + prob.n_f] = np.maximum(f0, 1e-9)
    N, r = t.size, Z.shape[0]

    prob.R = _noise_level(Z)
    nu, _ = prob.filters(th[None])
    if not np.all(np.isfinite(nu)):
        at = ", ".join(f"{k} = {v:.4g}" for k, v in zip(prob.names, th))
        raise EstimationError("fem: the Kalman filter cannot be formed at the starting values "
                              f"({at}): no stabilising Riccati solution; check the model and "
                              "start (a start estimated from a record that hardly excites the "
                              "model can be far off)")
    mp = mle.MLProblem(residuals=prob.residuals, names=prob.names, lower=lo, upper=hi,
                       typical=typ, fd_step=fd_step)
    history, iterations, floored = [], 0, []
    converged, reason, fit, pinned = False, "", None, False
    cycle, polish, last, trail = 0, 0, np.inf, []
    while cycle < max_relax + (_MAX_POLISH if converged else 0):
        cycle += 1
        th_prev = th.copy()
        Bhat = nu[0] @ nu[0].T / N
        prob.Linv = np.linalg.inv(np.linalg.cholesky(Bhat))
        history.append(float(N * r + N * np.linalg.slogdet(Bhat)[1]))
        with warnings.catch_warnings():
            # the bounds are computed once at the end, intensities at zero removed
            warnings.simplefilter("ignore", IdentifiabilityWarning)
            fit = mle.minimize_ml(mp, th, s_vv=np.ones(r), tol=_POLISH_TOL if converged else tol,
                                  max_iter=_POLISH_ITER if converged else max_iter,
                                  on_singular="warn", warn=False)
        th, iterations = fit.theta, iterations + fit.iterations
        nu, _ = prob.filters(th[None])
        th, change, low = _fr_compensation(prob, th, np.diag(nu[0] @ nu[0].T / N),
                                           rtol=_PIN_STEP if converged else 1e-8)
        floored = [o for o, f in zip(model.outputs, low) if f]
        nu, _ = prob.filters(th[None])
        if not (np.all(np.isfinite(nu)) and np.all(np.isfinite(prob.R))):
            at = ", ".join(f"{k} = {v:.4g}" for k, v in zip(prob.names, th))
            raise EstimationError(
                f"fem: the Kalman filter broke down in relaxation cycle {cycle} ({at}): no "
                "stabilising Riccati solution for the noise model the record gave; the record "
                "does not determine the model and its noise (too short, or too little "
                "excitation)")
        step = float(np.max(np.abs(th - th_prev) / np.maximum(np.abs(th), typ)))
        if converged:
            # polishing: the optimum pinned to rounding, so that it does not depend on the path.
            # The alternation converges linearly (ratio ρ per cycle, up to ~0.7 on the rig
            # models); every third cycle an Aitken jump y + ρ/(1−ρ) Δy along the last step
            # (y = parameters and log R) removes the slow mode.
            polish += 1
            moved = max(step, change)
            y = np.concatenate([th, np.log(prob.R)])
            trail.append(y)
            if moved < _PIN_STEP or (moved < _FLOOR_STEP and moved >= 0.9 * last):
                pinned = True       # below the pin, or at the rounding floor (steps stop shrinking)
                break
            last = moved
            if len(trail) == 3:
                d1, d2 = trail[1] - trail[0], trail[2] - trail[1]
                rho = float(d2 @ d1 / (d1 @ d1)) if d1 @ d1 > 0 else 0.0
                if 0.0 < rho < 0.95:
                    y = trail[2] + rho / (1.0 - rho) * d2
                    th_try = np.minimum(np.maximum(y[:th.size], lo), hi)
                    R_old, prob.R = prob.R, np.exp(y[th.size:])
                    nu_try, _ = prob.filters(th_try[None])
                    if np.all(np.isfinite(nu_try)):
                        th, nu = th_try, nu_try
                    else:
                        prob.R = R_old
                trail = []
        elif change < relax_tol and fit.converged:
            converged = True
            reason = (f"relaxation converged in {cycle} cycles (R changed by {change:.1e}); "
                      f"last Gauss–Newton stage: {fit.reason}")
    if not converged:
        reason = (f"max_relax={max_relax} relaxation cycles reached (R still changing by "
                  f"{change:.1e}); last Gauss–Newton stage: {fit.reason}")
    elif pinned:
        reason += f"; optimum pinned by {polish} polishing cycles (last step {step:.1e} relative)"
    else:
        reason += (f"; after {polish} polishing cycles the optimum still moves by {step:.1e} "
                   f"relative (R by {change:.1e})")
    if floored:
        warnings.warn(f"fem: the process noise explains all of the innovations of {floored}; "
                      "their measurement noise sits at its floor, 1e-3 of the innovation "
                      "variance (F-R compensation), not estimated: either the noise model "
                      "does not fit these channels (filtered, non-white measurements; a "
                      "coloured gust fitted as white noise: gust_state) or their measurement "
                      "noise is too small against the process noise to be told apart from "
                      "it; the innovations may then be coloured (compare "
                      "std_error_corrected)", FitWarning, stacklevel=2)
    Bhat = nu[0] @ nu[0].T / N
    prob.Linv = np.linalg.inv(np.linalg.cholesky(Bhat))
    history.append(float(N * r + N * np.linalg.slogdet(Bhat)[1]))
    v_w, dv = mp.evaluate(th)
    # intensities at their zero bound have no sensitivity and no bound: report them fixed
    at_zero = [j for j in range(prob.n_model, prob.n_model + prob.n_f) if th[j] <= 0.0]
    no_noise = None
    if prob.n_f and len(at_zero) == prob.n_f:
        no_noise = ("fem found no process noise: every intensity ("
                    + ", ".join(prob.f_names) + ") ends at zero, so this is the output-error "
                    "fit (method tdoe gives the same estimates)")
    keep = [j for j in range(len(prob.names)) if j not in at_zero]
    names = [prob.names[j] for j in keep]
    info = mle.information_matrix(dv[:, :, keep], np.ones(r))
    cov, bad = mle.covariance(info, names, on_singular=on_singular)
    offset = None
    if n_trim is not None and not bad:
        offset = _offset_test(prob, th, v_w, dv[:, :, keep], names, n_trim)
        if offset["note"]:
            warnings.warn(f"fem: {offset['note']}", FitWarning, stacklevel=2)
    cov_c = None
    if colored and not bad:
        cov_c = mle.colored_residual_covariance(v_w, dv[:, :, keep], np.ones(r), cov)
    if not converged and warn:
        warnings.warn(f"estimation did not converge: {reason}", ConvergenceWarning, stacklevel=2)
    C, P, K = prob.gain_and_c(th)
    f = th[prob.n_model:prob.n_model + prob.n_f]
    outputs = list(model.outputs)
    noise = np.concatenate([prob.R, f ** 2])
    final = dataclasses.replace(
        fit, theta=th[keep], cov=cov, info=info, v=nu[0], dv=dv[:, :, keep], s=noise,
        cost=history[-1], cost_history=history, iterations=iterations, converged=converged,
        reason=reason, unidentifiable=bad)
    fixed = pd.concat([prob.pm.fixed(),
                       pd.Series({prob.names[j]: 0.0 for j in at_zero}, dtype=float)])
    mu = model.units
    f_units = {k: f"{model.state_units.get(s, 'state unit')}/√s" if s in model.states
               else "per √s" for k, s in zip(prob.f_names, white)}
    f_units.update({f"f_{g.name}": f"{g.unit}/√s" for g in shaping})
    f_units.update({k: "s" for k in prob.tau_names})
    taus = prob.taus(th[None])[0]
    f_gust = f[len(white):]
    gust_info = {g.name: {"tau_s": float(tg), "rms": float(fg * np.sqrt(tg / 2.0)),
                          "unit": g.unit} for g, tg, fg in zip(shaping, taus, f_gust)}
    all_units = {k: mu.get(k, f_units.get(k, "")) for k in names}
    if units:
        all_units.update(units)
    return build_result(
        final, names, method="fem", model=model, model_name=model_name, maneuver=name,
        units=all_units, reference=reference, t=t, Z=Z, Y=Z - nu[0], output_names=outputs,
        noise_names=outputs + [f"process_{g}" for g in white + [g.name for g in shaping]],
        cov_corrected=cov_c,
        param_map=prob.pm, n_model=prob.n_model, fixed=fixed,
        band_hz=(0.0, 0.5 / float(t[1] - t[0])),
        info={"innovation_covariance": Bhat, "kalman_gain": K, "state_covariance": P,
              "measurement_noise": pd.Series(prob.R, index=outputs),
              "relaxation_cycles": cycle, "process_noise_columns": G,
              "gust_states": gust_info, "vibration_states": _vibration_info(vib, prob, th),
              **({} if no_noise is None else {"no_process_noise": no_noise}),
              **({} if offset is None else {"trim_samples": offset["samples"],
                                            "trim_offset_test": offset["statistic"],
                                            **({"trim": offset["note"]} if offset["note"]
                                               else {})})})
