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

Cost: per evaluation one matrix exponential, one Riccati solution and one
filter pass per parameter set; a rig-model fit takes about a second.

When the process-noise model does not match the disturbance
-----------------------------------------------------------
The Monte Carlo tests check white process noise, which the model assumes.
On the rig models (pitch, yaw, roll, 12 s, 3-2-1-1) with *first-order*
gusts of 0.5 s correlation time entering like the wind-axis velocity, and
``process_noise={"gust": column}`` (white noise where the gust enters),
16 seeds: fem's estimates scatter 1.2–33 times less than output error's,
but they are biased by up to 3.7 (pitch), 2.6 (yaw) and 6.3 (roll) times
that scatter (pitch ``m_w`` by 19 % of its value) and its bounds are
0.29–1.04 of the scatter.  A 0.5 s gust is not
white next to a 1 Hz short period; model it as a state (a shaping filter)
before trusting fem there.  (A first try with the gust state in the model
and its intensity estimated gave erratic fits on 4 seeds; not pursued yet.)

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
import warnings

import numpy as np
import pandas as pd
import scipy.linalg

from .. import mle
from ..exceptions import ConvergenceWarning, EstimationError, IdentifiabilityWarning
from ..models import LinearModel, delay_inputs, discretise, discretise_noise, propagate
from .common import ParamMap, as_record, build_result, start_mapping

__all__ = ["fem"]

_HOLDS = ("foh", "zoh")


def _noise_covariances(A, Gf, dt):
    """Discrete process-noise covariances Qd (nb, n, n) of ``x' = A x + Gf w``.

    By :func:`sidlib.models.discretise_noise` (its Cholesky factor), with a
    floor column ``1e-6`` of the noise scale on every state so that a
    distribution with an intensity at zero (a singular ``Qd``) still has a
    factor; it changes ``Qd`` by 1e-12 relative.
    """
    nb, n, _ = Gf.shape
    Qd = np.empty((nb, n, n))
    for b in range(nb):
        floor = 1e-6 * max(float(np.abs(Gf[b]).max()), 1e-6)
        _, Lq = discretise_noise(A[b], np.hstack([Gf[b], floor * np.eye(n)]), dt)
        Qd[b] = Lq @ Lq.T
    return Qd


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


class _FilterProblem:
    """Innovations of the steady-state Kalman filter, batched over parameter sets."""

    def __init__(self, model, t, U, Z, free, G, gust_names, *, x0, bias, hold):
        self.t, self.U, self.Z, self.hold = t, U, Z, hold
        self.dt = float(t[1] - t[0])
        self.pm = ParamMap(model, free)
        self.G = G
        self.f_names = [f"f_{g}" for g in gust_names]
        self.bias_idx = []
        for o in bias:
            if o not in model.outputs:
                raise EstimationError(f"bias: {o!r} is not an output of {model.name} "
                                      f"({list(model.outputs)})")
            self.bias_idx.append(list(model.outputs).index(o))
        self.n_model = len(self.pm.names)
        self.n_f = len(self.f_names)
        self.names = self.pm.names + self.f_names + [f"bias_{o}" for o in bias]
        self.x0 = np.zeros(len(model.states)) if x0 is None else np.asarray(x0, float).ravel()
        self.R = None          # measurement-noise variances (r,), set by the relaxation
        self.Linv = None       # inverse Cholesky factor of the weighting B̂

    def bounds(self):
        lo = np.full(len(self.names), -np.inf)
        hi = np.full(len(self.names), np.inf)
        lo[:self.n_model], hi[:self.n_model] = self.pm.lower, self.pm.upper
        lo[self.n_model:self.n_model + self.n_f] = 0.0
        return lo, hi

    def filters(self, thetas):
        """Innovations (nb, r, N) and the a-priori covariances P (nb, n, n)."""
        nb = thetas.shape[0]
        th_m = thetas[:, :self.n_model]
        f = thetas[:, self.n_model:self.n_model + self.n_f]
        mats = [self.pm.matrices(th) for th in th_m]
        A, B, C, D = (np.stack([mm[k] for mm in mats]) for k in range(4))
        Gf = self.G[None, :, :] * f[:, None, :]
        Phi, G0, G1 = discretise(A, B, self.dt, self.hold)
        Qd = _noise_covariances(A, Gf, self.dt)
        Z = self.Z
        r, N = Z.shape
        n = A.shape[1]
        out = np.full((nb, r, N), np.nan)
        Ps = np.full((nb, n, n), np.nan)
        Rm = np.diag(self.R)
        for b in range(nb):
            Zb = Z.copy()
            for i, o in enumerate(self.bias_idx):
                Zb[o] -= thetas[b, self.n_model + self.n_f + i]
            Ud = delay_inputs(self.t, self.U, self.pm.delays(th_m[b]))
            try:
                P = scipy.linalg.solve_discrete_are(Phi[b].T, C[b].T, Qd[b], Rm)
            except (np.linalg.LinAlgError, ValueError):
                continue
            Bk = C[b] @ P @ C[b].T + Rm
            K = np.linalg.solve(Bk, C[b] @ P).T                    # P Cᵀ B⁻¹ (B symmetric)
            Af = Phi[b] @ (np.eye(n) - K @ C[b])
            zd = Zb - D[b] @ Ud
            W = Phi[b] @ K @ zd[:, :-1] + G0[b] @ Ud[:, :-1] + G1[b] @ Ud[:, 1:]
            X = propagate(Af[None], W.T[None], self.x0[None])[0].T
            out[b] = zd - C[b] @ X
            Ps[b] = P
        return out, Ps

    def residuals(self, thetas):
        """Whitened innovations L⁻¹ ν (unit weighting for :func:`sidlib.mle.minimize_ml`)."""
        nu, _ = self.filters(thetas)
        return np.einsum("ij,bjk->bik", self.Linv, nu)

    def gain_and_c(self, theta):
        """(C, P, K) of the filter at one parameter vector."""
        C = self.pm.matrices(theta[:self.n_model])[2]
        _, P = self.filters(theta[None, :])
        P = P[0]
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


def _noise_level(Z):
    """Measurement-noise variance per channel from second differences (white noise: var/6)."""
    s = np.var(np.diff(Z, n=2, axis=1), axis=1) / 6.0
    return np.maximum(s, 1e-12 * np.maximum(np.var(Z, axis=1), 1e-30))


def _start_intensities(prob, th_model):
    """Starting process-noise intensities: state scale × √(2/1 s) × 0.1 (heuristic)."""
    try:
        _, X = prob.pm.fitted_model(th_model).simulate(prob.t, prob.U, return_states=True)
        scale = np.std(X, axis=1)
    except Exception:  # noqa: BLE001 - an unstable start diverges; fall back to the data
        scale = np.full(prob.G.shape[0], np.nan)
    if not np.all(np.isfinite(scale)) or np.max(scale) > 1e3 * max(np.max(np.abs(prob.Z)), 1e-12):
        C = prob.pm.matrices(th_model)[2]
        zs = np.std(prob.Z, axis=1)
        scale = np.abs(np.linalg.pinv(C)) @ zs
    scale = np.maximum(scale, 1e-6)
    col = np.abs(prob.G) * scale[:, None]
    return 0.1 * np.sqrt(2.0) * np.max(col, axis=0)


def fem(t_s, u, z, model, *, start=None, free=None, process_noise=None, x0=None, bias=(),
        hold="foh", tol=1e-6, max_iter=50, relax_tol=1e-3, max_relax=30, colored=True,
        on_singular="raise", name="", model_name=None, units=None, reference=None,
        fd_step=1e-5, warn=True):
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
    x0 : array_like, shape (n_states,), optional
        Initial state of the filter (SI), default zeros.
    bias : sequence of str
        Outputs given an estimated constant bias ``bias_<output>``.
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
        ``measurement_noise`` and ``relaxation_cycles``.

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
    free = list(model.free_names if free is None else free)
    G, gusts = _noise_columns(model, process_noise)
    prob = _FilterProblem(model, t, U, Z, free, G, gusts, x0=x0, bias=tuple(bias), hold=hold)
    sm = start_mapping(start)
    th = np.zeros(len(prob.names))
    th[:prob.n_model] = prob.pm.start(start)
    f0 = _start_intensities(prob, th[:prob.n_model])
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
        raise EstimationError("fem: the Kalman filter cannot be formed at the starting values "
                              "(no stabilising Riccati solution); check the model and start")
    mp = mle.MLProblem(residuals=prob.residuals, names=prob.names, lower=lo, upper=hi,
                       typical=typ, fd_step=fd_step)
    history, iterations, floored = [], 0, []
    converged, reason, fit = False, "", None
    for cycle in range(1, max_relax + 1):
        Bhat = nu[0] @ nu[0].T / N
        prob.Linv = np.linalg.inv(np.linalg.cholesky(Bhat))
        history.append(float(N * r + N * np.linalg.slogdet(Bhat)[1]))
        with warnings.catch_warnings():
            # the bounds are computed once at the end, intensities at zero removed
            warnings.simplefilter("ignore", IdentifiabilityWarning)
            fit = mle.minimize_ml(mp, th, s_vv=np.ones(r), tol=tol, max_iter=max_iter,
                                  on_singular="warn", warn=False)
        th, iterations = fit.theta, iterations + fit.iterations
        nu, _ = prob.filters(th[None])
        th, change, low = _fr_compensation(prob, th, np.diag(nu[0] @ nu[0].T / N))
        floored = [o for o, f in zip(model.outputs, low) if f]
        nu, _ = prob.filters(th[None])
        if change < relax_tol and fit.converged:
            converged = True
            reason = (f"relaxation converged in {cycle} cycles (R changed by {change:.1e}); "
                      f"last Gauss–Newton stage: {fit.reason}")
            break
    else:
        reason = (f"max_relax={max_relax} relaxation cycles reached (R still changing by "
                  f"{change:.1e}); last Gauss–Newton stage: {fit.reason}")
    if floored:
        warnings.warn(f"fem: the process noise explains all of the innovations of {floored}; "
                      "their measurement noise sits at its floor, 1e-3 of the innovation "
                      "variance (F-R compensation): the noise model does not fit these "
                      "channels (e.g. filtered, non-white measurements)", UserWarning,
                      stacklevel=2)
    Bhat = nu[0] @ nu[0].T / N
    prob.Linv = np.linalg.inv(np.linalg.cholesky(Bhat))
    history.append(float(N * r + N * np.linalg.slogdet(Bhat)[1]))
    v_w, dv = mp.evaluate(th)
    # intensities at their zero bound have no sensitivity and no bound: report them fixed
    at_zero = [j for j in range(prob.n_model, prob.n_model + prob.n_f) if th[j] <= 0.0]
    keep = [j for j in range(len(prob.names)) if j not in at_zero]
    names = [prob.names[j] for j in keep]
    info = mle.information_matrix(dv[:, :, keep], np.ones(r))
    cov, bad = mle.covariance(info, names, on_singular=on_singular)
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
               else "per √s" for k, s in zip(prob.f_names, gusts)}
    all_units = {k: mu.get(k, f_units.get(k, "")) for k in names}
    if units:
        all_units.update(units)
    return build_result(
        final, names, method="fem", model=model, model_name=model_name, maneuver=name,
        units=all_units, reference=reference, t=t, Z=Z, Y=Z - nu[0], output_names=outputs,
        noise_names=outputs + [f"process_{g}" for g in gusts], cov_corrected=cov_c,
        param_map=prob.pm, n_model=prob.n_model, fixed=fixed,
        band_hz=(0.0, 0.5 / float(t[1] - t[0])),
        info={"innovation_covariance": Bhat, "kalman_gain": K, "state_covariance": P,
              "measurement_noise": pd.Series(prob.R, index=outputs),
              "relaxation_cycles": cycle, "process_noise_columns": G})
