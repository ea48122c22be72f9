"""Data compatibility check: gyro scale factors and biases from attitudes.

The rates measured by the gyros and the attitudes from the IMU's fusion
filter must obey the rotational kinematics (Sec. VI.B).  With the sensor
model of Eq. 12, ``y_m = (1 + lambda) y + b``, the true rate is
``(p_m - b_p)/(1 + lambda_p)``, and integrating the kinematics

* linear (Eqs. 9-11 with 24-26):  phi' = (p_m - b_p)/(1 + lambda_p), etc.;
* nonlinear (Eqs. 6-8): phi' = p + (q sin phi + r cos phi) tan theta, ...
  with p, q, r the corrected rates,

from estimated initial attitudes reconstructs the attitudes.  The gyro
errors are the values that make the reconstruction match the measured
attitudes: a time-domain maximum-likelihood output-error problem, solved by
a modified Newton-Raphson (Gauss-Newton) iteration with a Levenberg-Marquardt
safeguard, the measurement noise covariance re-estimated from the residuals
at every iteration, and convergence declared on the relative change of the
cost.

Standard errors
---------------
The paper quotes the Cramér-Rao bounds (square roots of the diagonal of the
inverse information matrix), which assume white residuals.  They are *not*
honest here: the gyro noise, integrated by the kinematics, is a random walk
in the reconstructed attitudes, so the output-error residuals are strongly
coloured.  On the virtual rig (100 noise seeds per axis) the plain bounds
are 4-7 times too small for the scale factors and 35-40 times too small for
the biases, whose sensitivity (a ramp in time) sees exactly the
low-frequency drift.  Smoothing the gyros first (the paper's alternative,
``smooth_gyros=True``) does not change this: integration already suppresses
the high-frequency noise that smoothing removes, and the random walk comes
from the noise inside the signal band, which no smoother can separate from
the motion -- so the results agree closely with and without smoothing, as
the paper found, and both need a correction.

The classical coloured-residual correction (Morelli & Klein 1997; the
sandwich M⁻¹QM⁻¹ with Q from the residual autocorrelation) fixes the scale
factors but leaves the biases 3-4 times too small: a random walk is not
stationary, and the fit removes its low-frequency content along with the
bias and initial attitude, so the residuals no longer show it.  The default
(``covariance="colored"``) therefore writes the score by summation by parts
in terms of the residual *increments*, which are stationary, takes their
sample spectrum above 2/T, and below 2/T -- where the fit has removed it --
the level implied by the white-noise floor of the gyro itself (measured from
its high-frequency Fourier sine coefficients, :func:`sidlib.transforms.smooth`).
These standard errors match the Monte Carlo scatter to within about 10 %
(``tests/test_compat.py``), for the virtual rig's fused attitudes and for
attitudes with independent white noise alike.  All three are reported in
:attr:`CompatibilityResult.std_errors_by_method`.

Small-angle kinematics
----------------------
The linear kinematics (the default, as in the paper) drop the terms of
Eqs. 6-8 that grow with the attitudes.  When they are used, the record
itself measures what that costs.  Integrated, the dropped terms are a known
signal ``E`` (the full minus the linear Euler-angle rates, from the
corrected gyros and the measured phi, theta).  If the attitudes obey the
full kinematics, the measured attitudes are the linear model plus ``E``,
and one Gauss-Newton step says the linear fit is off by ``d = M⁻¹ S' R⁻¹
E`` (``S`` the output sensitivities, ``M`` the information matrix): to
first order the difference between the linear and the nonlinear fits (on a
record at 10 deg of bank and 6 deg of pitch, 0.0107 for lambda_q and
0.000636 rad/s for b_q, against 0.0110 and 0.000645 by fitting both).  It
costs one integral and one solve with matrices the fit has (0.3-0.6 ms on
the committed 30 s records, against 20-40 ms for the whole check); fitting
the nonlinear kinematics as well would cost more than the check itself.

``d`` alone would also flag records whose attitudes obey the *linear*
kinematics at large angles -- the virtual rig's, whose axes are integrated
separately (``data/hawk/roll_112``, at 20 deg of bank, has ``d`` of 4
standard errors on lambda_q, and the linear fit is the right one there).
So the record is also asked which kinematics it follows: the amplitude
``alpha`` of ``E`` in the residuals, fitted jointly with the parameters (0
if the linear kinematics hold, 1 if the full ones do; the first-order
likelihood ratio of the two prefers the full kinematics when ``alpha >
1/2``), with the coloured-residual standard error of the default
covariance (1.5-2.5 ms more, asked only when ``d`` is large).  A
:class:`~sidlib.exceptions.CompatibilityWarning` says to use
``kinematics="nonlinear"`` when some ``|d|`` exceeds one standard error
(the coloured one of ``covariance="colored"``, whatever ``covariance`` is)
and the residuals do not reject the full kinematics (``alpha`` less than 2
standard errors below 1).  Without p, q, r, phi and theta (which the
nonlinear kinematics need as well) there is no check.

References
----------
.. [1] Klein, V., and Morelli, E. A., *Aircraft System Identification:
   Theory and Practice*, AIAA, 2006, Chapters 6 (output error,
   coloured residuals) and 10 (data compatibility).
.. [2] Morelli, E. A., and Klein, V., "Accurate estimation of Cramér-Rao
   bounds for colored residuals", *Journal of Guidance, Control, and
   Dynamics*, 20(2), 1997.
.. [3] Jategaonkar, R. V., *Flight Vehicle System Identification*, AIAA,
   2006, Chapter 10 (flight path reconstruction).
"""

from __future__ import annotations

import json
import math
import os
import pathlib
import warnings
from dataclasses import dataclass

import numpy as np

from ._threads import single_blas_thread
from .exceptions import (CompatibilityWarning, ConvergenceWarning, IdentifiabilityError,
                         IdentifiabilityWarning, InputError, ManeuverError, SaturationWarning)
from .io import ATTITUDE_COLUMNS, GYRO_COLUMNS, find_saturation
from .mle import MLProblem, minimize_ml
from .mle import covariance as ml_covariance   # (compat has a covariance= option)
from .transforms import smooth
from .results import (FitResult, axis_index, frame_from_dict, frame_to_dict, json_number, labels,
                      with_fit_fields_doc)
from ._lazy import lazy_module

# imported on first use: ``sidlib estimate`` never needs them (issue 12)
pd = lazy_module("pandas")

__all__ = [
    "estimate_compatibility",
    "CompatibilityResult",
    "apply_compatibility",
    "reconstruct_attitudes",
    "GYRO_PARAMS",
    "METHOD",
]

#: The ``method`` label of the JSON output.
METHOD = "tdoe-compat"
#: Gyro -> attitude of the linear kinematics (Eqs. 9-11).
_ATTITUDE_OF = {"p": "phi", "q": "theta", "r": "psi"}
_GYROS = GYRO_COLUMNS
_ATTITUDES = ATTITUDE_COLUMNS
#: Parameter names of the command-line contract, in order.
GYRO_PARAMS = ("lambda_p", "b_p", "lambda_q", "b_q", "lambda_r", "b_r")
_MIN_SAMPLES = 100
_MIN_DURATION_S = 2.0
_HIGH_CORR = 0.9
_COVARIANCES = ("colored", "morelli-klein", "cramer-rao")
_SINGULAR_CORR = 0.999


# -- integration ------------------------------------------------------------

def _interval_integrals(g, dt):
    """Integrals of the piecewise-cubic interpolant of ``g`` over each interval.

    Interior intervals use the 4-point rule dt(-g0 + 13 g1 + 13 g2 - g3)/24,
    the first and last the one-sided dt(9 g0 + 19 g1 - 5 g2 + g3)/24;
    error O(dt^4) per unit time (the trapezoid rule's O(dt^2) acts as a
    spurious scale factor of about (w dt)^2/12 on a sinusoid).
    """
    I = np.empty(g.shape[:-1] + (g.shape[-1] - 1,))
    I[..., 1:-1] = (-g[..., :-3] + 13 * g[..., 1:-2] + 13 * g[..., 2:-1] - g[..., 3:]) / 24
    I[..., 0] = (9 * g[..., 0] + 19 * g[..., 1] - 5 * g[..., 2] + g[..., 3]) / 24
    I[..., -1] = (9 * g[..., -1] + 19 * g[..., -2] - 5 * g[..., -3] + g[..., -4]) / 24
    return I * dt


def _cumulative_integral(g, dt):
    I = _interval_integrals(g, dt)
    out = np.zeros(g.shape)
    out[..., 1:] = np.cumsum(I, axis=-1)
    return out


def _midpoints(g):
    """Cubic-interpolated values half-way between samples."""
    m = np.empty(g.shape[:-1] + (g.shape[-1] - 1,))
    m[..., 1:-1] = (-g[..., :-3] + 9 * g[..., 1:-2] + 9 * g[..., 2:-1] - g[..., 3:]) / 16
    m[..., 0] = (5 * g[..., 0] + 15 * g[..., 1] - 5 * g[..., 2] + g[..., 3]) / 16
    m[..., -1] = (5 * g[..., -1] + 15 * g[..., -2] - 5 * g[..., -3] + g[..., -4]) / 16
    return m


def _euler_rates(att, w):
    """Eqs. 6-8: attitude rates from attitudes (..., 3) and body rates (..., 3)."""
    phi, theta = att[..., 0], att[..., 1]
    p, q, r = w[..., 0], w[..., 1], w[..., 2]
    sp, cp = np.sin(phi), np.cos(phi)
    ct = np.cos(theta)
    a = q * sp + r * cp
    return np.stack([p + a * np.tan(theta), q * cp - r * sp, a / ct], axis=-1)


def _integrate_nonlinear(att0, w, w_mid, dt):
    """RK4 of Eqs. 6-8; att0 (B, 3), w (B, 3, N), w_mid (B, 3, N-1) -> (B, 3, N)."""
    B, _, N = w.shape
    out = np.empty((B, 3, N))
    x = np.array(att0, dtype=float)
    out[:, :, 0] = x
    wk = np.moveaxis(w, 2, 0)
    wm = np.moveaxis(w_mid, 2, 0)
    for k in range(N - 1):
        k1 = _euler_rates(x, wk[k])
        k2 = _euler_rates(x + 0.5 * dt * k1, wm[k])
        k3 = _euler_rates(x + 0.5 * dt * k2, wm[k])
        k4 = _euler_rates(x + dt * k3, wk[k + 1])
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        out[:, :, k + 1] = x
    return out


def reconstruct_attitudes(t, rates, initial, *, kinematics="linear"):
    """Attitudes obtained by integrating body rates (Eqs. 6-8 or 9-11).

    Parameters
    ----------
    t : array_like (N,), s
        Uniform sample times.
    rates : array_like (3, N), rad/s
        Body rates p, q, r (already corrected for scale factor and bias).
    initial : array_like (3,), rad
        phi, theta, psi at ``t[0]``.
    kinematics : {"linear", "nonlinear"}
        Eqs. 9-11 or Eqs. 6-8.

    Returns
    -------
    ndarray (3, N), rad
        phi, theta, psi.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0, 2.0, 0.01)
    >>> w = np.vstack([np.cos(t), 0 * t, 0 * t])
    >>> att = reconstruct_attitudes(t, w, [0, 0, 0])
    >>> bool(np.allclose(att[0], np.sin(t), atol=1e-9))
    True
    """
    t = np.asarray(t, float)
    w = np.asarray(rates, float)
    dt = float(np.mean(np.diff(t)))
    if w.shape != (3, t.size):
        raise InputError(f"rates must have shape (3, {t.size}), got {w.shape}")
    x0 = np.asarray(initial, float).reshape(3)
    if kinematics == "linear":
        return x0[:, None] + _cumulative_integral(w, dt)
    if kinematics == "nonlinear":
        return _integrate_nonlinear(x0[None], w[None], _midpoints(w)[None], dt)[0]
    raise InputError(f"kinematics must be 'linear' or 'nonlinear', got {kinematics!r}")


# -- the estimation problem ---------------------------------------------------

class _Segment:
    """One maneuver prepared for the estimator."""

    def __init__(self, m, gyros, attitudes, kinematics, smooth_gyros, name):
        self.name = name
        self.t = m.t - m.t[0]
        self.dt = float(m.dt)
        self.raw = {c: m[c] for c in _GYROS if c in m.columns}
        g = {}
        self.gyro_noise = {}
        # the smoothing (its noise floor, and the smoothed gyro with smooth_gyros) of
        # the gyros this fit reads: with linear kinematics each calibrated gyro
        # against its own attitude only (issue 12: a pitch check smoothed p and r
        # too, two thirds of its smoothing for values nothing read); nonlinear
        # kinematics integrate all three
        used = self.raw if kinematics == "nonlinear" else [c for c in self.raw if c in gyros]
        for c in used:
            res = smooth(self.raw[c], self.dt)
            self.gyro_noise[c] = float(res.noise_std)
            g[c] = res.x if smooth_gyros else self.raw[c]
        self.g = g
        z = {}
        for a in attitudes:
            v = m[a]
            z[a] = np.unwrap(v) if a == "psi" else v
        self.z = z
        self.attitudes = list(attitudes)
        self.gyros = list(gyros)
        self.kinematics = kinematics
        if kinematics == "linear":
            self.G = {c: _cumulative_integral(g[c], self.dt) for c in gyros}
        else:
            self.g3 = np.vstack([g[c] for c in _GYROS])
            self.g3_mid = _midpoints(self.g3)

    def initial_guess(self):
        return np.array([self.z[a][0] for a in self.attitudes])

    def simulate(self, lam, b, x0, att_scale, att_bias):
        """Modelled measured attitudes, (B, n_att, N).

        lam, b : dict gyro -> (B,) ; x0 : (B, n_att) ; att_scale/bias: (B, n_att)
        """
        B = x0.shape[0]
        N = self.t.size
        if self.kinematics == "linear":
            y = np.empty((B, len(self.attitudes), N))
            for i, a in enumerate(self.attitudes):
                c = _GYRO_OF[a]
                y[:, i] = x0[:, i, None] + (self.G[c][None] - b[c][:, None] * self.t[None]) \
                    / (1.0 + lam[c])[:, None]
        else:
            w = np.broadcast_to(self.g3, (B, 3, N)).copy()
            wm = np.broadcast_to(self.g3_mid, (B, 3, N - 1)).copy()
            for i, c in enumerate(_GYROS):
                if c in lam:
                    k = (1.0 + lam[c])[:, None]
                    w[:, i] = (w[:, i] - b[c][:, None]) / k
                    wm[:, i] = (wm[:, i] - b[c][:, None]) / k
            init = np.zeros((B, 3))
            for i, a in enumerate(self.attitudes):
                init[:, _ATTITUDES.index(a)] = x0[:, i]
            full = _integrate_nonlinear(init, w, wm, self.dt)
            y = full[:, [_ATTITUDES.index(a) for a in self.attitudes]]
        return (1.0 + att_scale)[:, :, None] * y + att_bias[:, :, None]

    def measured(self):
        return np.vstack([self.z[a] for a in self.attitudes])


_GYRO_OF = {v: k for k, v in _ATTITUDE_OF.items()}


class _Problem:
    """Parameter bookkeeping over one or several segments."""

    def __init__(self, segments, gyros, attitude_errors):
        self.segments = segments
        self.gyros = gyros
        self.attitudes = segments[0].attitudes
        names = []
        for c in gyros:
            names += [f"lambda_{c}", f"b_{c}"]
        self.n_gyro = len(names)
        if attitude_errors:
            for a in self.attitudes:
                names += [f"lambda_{a}", f"b_{a}"]
        self.n_main = len(names)
        multi = len(segments) > 1
        for s in segments:
            for a in self.attitudes:
                names.append(f"{a}0" + (f"[{s.name}]" if multi else ""))
        self.names = names
        self.attitude_errors = attitude_errors
        self.scale = np.array([1e-5 if n.startswith("lambda") else 1e-6 for n in names])

    def start(self):
        th = np.zeros(len(self.names))
        n0 = self.n_main
        for i, s in enumerate(self.segments):
            k = len(self.attitudes)
            th[n0 + i * k: n0 + (i + 1) * k] = s.initial_guess()
        return th

    def simulate(self, TH):
        """TH (B, P) -> list over segments of (B, n_att, N)."""
        TH = np.atleast_2d(TH)
        B = TH.shape[0]
        lam = {c: TH[:, 2 * i] for i, c in enumerate(self.gyros)}
        b = {c: TH[:, 2 * i + 1] for i, c in enumerate(self.gyros)}
        na = len(self.attitudes)
        if self.attitude_errors:
            sc = TH[:, self.n_gyro:self.n_main:2]
            bi = TH[:, self.n_gyro + 1:self.n_main:2]
        else:
            sc = bi = np.zeros((B, na))
        out = []
        for i, s in enumerate(self.segments):
            x0 = TH[:, self.n_main + i * na: self.n_main + (i + 1) * na]
            out.append(s.simulate(lam, b, x0, sc, bi))
        return out

    def residuals_and_sensitivities(self, th):
        P = th.size
        TH = np.tile(th, (2 * P + 1, 1))
        for a in range(P):
            TH[1 + 2 * a, a] += self.scale[a]
            TH[2 + 2 * a, a] -= self.scale[a]
        sims = self.simulate(TH)
        v, S = [], []
        for s, y in zip(self.segments, sims):
            v.append(s.measured() - y[0])
            S.append(np.stack([(y[1 + 2 * a] - y[2 + 2 * a]) / (2 * self.scale[a])
                               for a in range(P)], axis=-1))       # (n_att, N, P)
        return np.concatenate(v, axis=1), np.concatenate(S, axis=1), sims

    def residuals(self, th):
        sims = self.simulate(th[None])
        return np.concatenate([s.measured() - y[0] for s, y in zip(self.segments, sims)], axis=1)


def _fit(problem, max_iter, tol):
    """Maximum-likelihood fit by the estimators' modified Newton-Raphson core.

    Returns ``(theta, v, S, R, M, converged, iterations, cost)`` with ``v``
    the residuals (n_att, N), ``S`` the output sensitivities (n_att, N, P),
    ``R`` the residual variances and ``M`` the information matrix.
    """
    def residuals(TH):
        sims = problem.simulate(TH)
        return np.concatenate([s.measured()[None] - y for s, y in zip(problem.segments, sims)],
                              axis=-1)

    th0 = problem.start()
    v0, S0, _ = problem.residuals_and_sensitivities(th0)

    def jacobian(th):
        if np.array_equal(th, th0):           # the start's, computed once for the check below
            return v0, -S0
        v, S, _ = problem.residuals_and_sensitivities(th)
        return v, -S

    def refuse(params):
        raise IdentifiabilityError(
            "singular information matrix: the record does not determine "
            + ", ".join(params) + " (no motion on that axis, or parameters confounded); "
            "restrict gyros= or use another maneuver", params=params) from None

    # a parameter the record does not determine is so at the start already (the kinematics
    # barely bend the sensitivities): say so now, not after max_iter iterations that creep
    # along the singular direction (30-60 s with nonlinear kinematics and attitude errors)
    w0 = 1.0 / np.maximum(np.mean(v0 * v0, axis=1), 1e-300)       # the fit's first weights
    try:
        ml_covariance(np.einsum("onp,o,onq->pq", S0, w0, S0), list(problem.names))
    except IdentifiabilityError as exc:
        refuse(exc.params)
    ml = MLProblem(residuals, list(problem.names), jacobian=jacobian)
    try:
        fit = minimize_ml(ml, th0, tol=tol, max_iter=max_iter, warn=False)
    except IdentifiabilityError as exc:
        refuse(exc.params)
    return (fit.theta, fit.v, -fit.dv, fit.s, fit.info, fit.converged, fit.iterations,
            fit.cost)


def _score_spectrum_information(U, D, P_d, L):
    """sum over outputs and frequencies of P_d |U(f)|^2 (one-sided rfft bins)."""
    w = np.full(U.shape[1], 2.0)
    w[0] = 1.0
    if L % 2 == 0:
        w[-1] = 1.0
    Q = np.einsum("f,jf,jfa,jfb->ab", w, P_d, np.conj(U), U).real / L
    return 0.5 * (Q + Q.T)


def _morelli_klein_information(S, v, R):
    """Middle term of the sandwich for coloured residuals (Morelli & Klein 1997).

    Q_ab = sum_jl sum_ik u_aj(i) u_bl(k) r_jl(i-k), u = R^-1 S, r_jl the
    biased sample cross-correlation of the residuals over all lags,
    evaluated with zero-padded FFTs.
    """
    n_out, N, P = S.shape
    L = 1 << int(math.ceil(math.log2(2 * N)))
    U = np.fft.rfft(S / R[:, None, None], n=L, axis=1)       # (n_out, F, P)
    V = np.fft.rfft(v, n=L, axis=1)                           # (n_out, F)
    A = np.einsum("jfa,jf->fa", U, np.conj(V))               # (F, P)
    w = np.full(A.shape[0], 2.0)
    w[0] = 1.0
    if L % 2 == 0:
        w[-1] = 1.0
    Q = np.real(np.einsum("f,fa,fb->ab", w, np.conj(A), A)) / (L * N)
    return 0.5 * (Q + Q.T)


def _increment_information(S, v, R, q_dc, dt, f_split_hz):
    """Sandwich middle term for residuals with stationary increments.

    The score sum_k u_k v_k (u = R^-1 S) is rewritten by summation by parts
    as u-tail-sums times residual increments d_k = v_k - v_(k-1), which
    are stationary even when v is a random walk (integrated gyro noise).
    Its variance is sum_f P_d(f) |U(f)|^2 with P_d the sample spectrum of
    the increments -- except below ``f_split_hz`` (2/T), where the fit has
    removed the increments' zero-frequency content along with the bias and
    initial attitude, so P_d there is the random walk's intensity ``q_dc``
    (from the gyro white-noise floor).  The term in v_0 is negligible
    (checked by Monte Carlo) and left out.
    """
    u = S / R[:, None, None]
    U = np.cumsum(u[:, ::-1], axis=1)[:, ::-1][:, 1:]        # tail sums, k >= 1
    d = np.diff(v, axis=1)
    n = d.shape[1]
    L = 1 << int(math.ceil(math.log2(2 * n)))
    Uf = np.fft.rfft(U, n=L, axis=1)
    Df = np.fft.rfft(d, n=L, axis=1)
    f = np.fft.rfftfreq(L, dt)
    P_d = np.abs(Df) ** 2 / n
    P_d[:, f < f_split_hz] = np.asarray(q_dc)[:, None]
    return _score_spectrum_information(Uf, Df, P_d, L)


def _random_walk_intensity(segment, th, problem):
    """Variance per sample of the attitude increments due to white gyro noise."""
    dt = segment.dt
    sig = {c: segment.gyro_noise.get(c, 0.0) for c in _GYROS}
    kap = {c: 1.0 for c in _GYROS}
    for i, c in enumerate(problem.gyros):
        kap[c] = 1.0 / (1.0 + th[2 * i])
    out = []
    for a in segment.attitudes:
        if segment.kinematics == "linear":
            c = _GYRO_OF[a]
            out.append((kap[c] * sig[c] * dt) ** 2)
        else:
            # time-averaged squares of the Euler-rate matrix rows (Eqs. 6-8)
            phi, theta = segment.z["phi"], segment.z["theta"]
            sp, cp, tt, ct = np.sin(phi), np.cos(phi), np.tan(theta), np.cos(theta)
            rows = {"phi": (1.0, sp * tt, cp * tt), "theta": (0.0, cp, -sp),
                    "psi": (0.0, sp / ct, cp / ct)}[a]
            out.append(dt ** 2 * sum(float(np.mean(np.square(l))) * (kap[c] * sig[c]) ** 2
                                     for l, c in zip(rows, _GYROS)))
    return np.array(out)


# -- the result ----------------------------------------------------------------

def _param_units(names):
    """Units of the compatibility parameters: lambda dimensionless, b in rad/s or rad."""
    return {n: "-" if n.startswith("lambda_") else
            ("rad/s" if n[2:] in _GYROS else "rad") for n in names}


@with_fit_fields_doc
@dataclass(frozen=True, eq=False, kw_only=True, repr=False)
class CompatibilityResult(FitResult):
    """Gyro scale factors and biases estimated by the compatibility check.

    ``params`` are ``lambda_<g>`` (dimensionless) and ``b_<g>`` [rad/s] for
    each gyro estimated, then ``lambda_<att>``/``b_<att>`` [rad] when the
    attitude error model was on; ``std_errors`` and ``cov`` are the
    coloured-residual corrected Cramér-Rao bounds by default (see
    ``covariance``); ``reference["truth"]`` holds the true values of a
    simulated record.

    Attributes
    ----------
    cr_std_errors : pandas.Series, optional
        Plain Cramér-Rao bounds (white residuals assumed, as in the paper).
    std_errors_by_method : pandas.DataFrame, optional
        Standard errors by each ``covariance`` choice (columns
        ``colored``, ``morelli-klein``, ``cramer-rao``), for comparison.
    nuisance : pandas.DataFrame, optional
        Initial attitudes [rad]: estimate and std_error.
    kinematics : str
        ``"linear"`` (Eqs. 9-11) or ``"nonlinear"`` (Eqs. 6-8).
    covariance : str
        ``"colored"``, ``"morelli-klein"`` or ``"cramer-rao"``: what
        ``std_errors`` are.
    attitudes : pandas.DataFrame, optional
        Index t [s] (concatenated segments carry a ``segment`` level);
        columns ``<att>_measured`` and ``<att>_reconstructed`` [rad].  Not
        written to JSON (None when read back).
    residuals : pandas.DataFrame, optional
        Measured minus reconstructed attitudes [rad] (not written to JSON).
    noise : pandas.DataFrame, optional
        Per axis: ``gyro_noise_rad_s`` (white noise floor of the gyro from
        its Fourier sine coefficients), ``residual_rms_rad``.
    smooth_gyros : bool
        Whether the gyros were Fourier-smoothed before the estimation.
    maneuvers : tuple of str
        Names of the maneuvers used.
    warnings : tuple of str
        The messages of the sidlib warnings raised by the estimation
        (saturation, convergence, identifiability, small-angle kinematics).

    Notes
    -----
    The JSON document (:meth:`to_json`) has the shape of ``sidlib estimate
    --json`` and adds ``corrections`` (the gyro corrections
    :func:`apply_compatibility` reads), ``kinematics``,
    ``covariance_method``, ``std_errors_by_method``, ``nuisance``,
    ``noise``, ``smooth_gyros``, ``maneuvers`` and ``warnings``.
    """

    method: str = METHOD
    cr_std_errors: pd.Series | None = None
    std_errors_by_method: pd.DataFrame | None = None
    nuisance: pd.DataFrame | None = None
    kinematics: str = "linear"
    covariance: str = "colored"
    attitudes: pd.DataFrame | None = None
    residuals: pd.DataFrame | None = None
    noise: pd.DataFrame | None = None
    smooth_gyros: bool = False
    maneuvers: tuple = ()
    warnings: tuple = ()

    def _subject(self):
        return f"({self.kinematics} kinematics) of {', '.join(self.maneuvers) or 'data'}"

    def _extra_dict(self):
        def table(df):
            return None if df is None else frame_to_dict(df)

        return {"corrections": {k: json_number(v) for k, v in self.params.items() if k in GYRO_PARAMS},
                "kinematics": self.kinematics, "covariance_method": self.covariance,
                "std_errors_by_method": table(self.std_errors_by_method),
                "nuisance": table(self.nuisance), "noise": table(self.noise),
                "smooth_gyros": bool(self.smooth_gyros), "maneuvers": list(self.maneuvers),
                "warnings": [str(w) for w in self.warnings]}

    @classmethod
    def _extra_kwargs(cls, d):
        def table(key):
            return None if d.get(key) is None else frame_from_dict(d[key], key)

        by_method = table("std_errors_by_method")
        noise = table("noise")
        if noise is not None:
            noise.index.name = "attitude"
        return {"kinematics": str(d.get("kinematics", "linear")),
                "covariance": str(d.get("covariance_method", "colored")),
                "std_errors_by_method": by_method, "nuisance": table("nuisance"),
                "noise": noise,
                "cr_std_errors": None if by_method is None or "cramer-rao" not in by_method
                else by_method["cramer-rao"].rename(None),
                "smooth_gyros": bool(d.get("smooth_gyros", False)),
                "maneuvers": tuple(str(m) for m in d.get("maneuvers") or ()),
                "warnings": tuple(str(w) for w in d.get("warnings") or ())}

    def corrected(self, maneuver):
        """The maneuver with its gyros corrected: (y_m - b)/(1 + lambda).

        Parameters
        ----------
        maneuver : sidlib.io.Maneuver

        Returns
        -------
        sidlib.io.Maneuver
        """
        return apply_compatibility(maneuver, self)

    def plot(self, attitude=None, **kwargs):
        """Measured vs reconstructed attitudes (Figs. 7-9), see
        :func:`sidlib.plotting.plot_compatibility`.

        Parameters
        ----------
        attitude : str, optional
            ``"phi"``, ``"theta"`` or ``"psi"``; all when None.
        **kwargs
            Passed on.

        Returns
        -------
        matplotlib.figure.Figure
        """
        if self.attitudes is None:
            raise InputError("this result holds no attitude reconstruction (read from JSON?); "
                             "re-run estimate_compatibility to plot it")
        from .plotting.compat import plot_compatibility
        return plot_compatibility(self, attitude=attitude, **kwargs)


# -- public functions ---------------------------------------------------------------

def _as_segments(maneuver):
    if isinstance(maneuver, (list, tuple)):
        if not maneuver:
            raise ManeuverError("no maneuver given")
        return list(maneuver)
    return [maneuver]


def _validate(m, needed):
    file = getattr(m, "path", None)
    for c in needed:
        if c not in m.columns:
            raise ManeuverError(f"the compatibility check needs column {c!r} "
                                f"(have: {', '.join(m.columns)})", file=file, column=c)
    n = len(m.t)
    if n < _MIN_SAMPLES or m.duration_s < _MIN_DURATION_S:
        raise ManeuverError(
            f"record too short for a compatibility check: {n} samples, "
            f"{m.duration_s:g} s (need at least {_MIN_SAMPLES} samples and "
            f"{_MIN_DURATION_S:g} s)", file=file)
    for c in needed:
        x = m[c]
        bad = np.flatnonzero(~np.isfinite(x))
        if bad.size:
            raise ManeuverError("NaN or Inf value", file=file, column=c, row=int(bad[0]) + 1)
    sat = [f for c, f in find_saturation(m).items() if c in needed]
    if sat:
        seen = all(f.range_rad_s is None for f in sat)      # no range known: the data's word
        warnings.warn(
            f"{m.name}: " + "; ".join(f.describe() for f in sat)
            + ("; if clipped, the" if seen else "; the") + " compatibility estimates will be "
            "biased", SaturationWarning, stacklevel=4)


def _check_options(kinematics, covariance, max_iter, tol):
    """Refuse option values :func:`estimate_compatibility` does not know."""
    if kinematics not in ("linear", "nonlinear"):
        raise InputError(f"kinematics must be 'linear' or 'nonlinear', got {kinematics!r}")
    if covariance not in _COVARIANCES:
        raise InputError(f"covariance must be one of {_COVARIANCES}, got {covariance!r}")
    if int(max_iter) < 1:
        raise InputError(f"max_iter must be at least 1, got {max_iter!r}")
    if not tol > 0:
        raise InputError(f"tol must be positive, got {tol!r}")


def _channels(first, gyros, kinematics):
    """Gyros to calibrate, attitudes to fit and every column needed."""
    if gyros is None:
        gyros = [c for c in _GYROS if c in first.columns]
        if not gyros:
            raise ManeuverError("no gyro column (p, q or r) in the record",
                                file=getattr(first, "path", None), column="p")
    else:
        gyros = list(gyros)
        bad = [c for c in gyros if c not in _GYROS]
        if bad or not gyros:
            raise InputError(f"gyros must be a non-empty subset of ('p', 'q', 'r'), got {gyros!r}")
        gyros = [c for c in _GYROS if c in gyros]
    if kinematics == "linear":
        attitudes = [_ATTITUDE_OF[c] for c in gyros]
        return gyros, attitudes, gyros + attitudes
    attitudes = [a for a in _ATTITUDES if a in first.columns or a != "psi"]
    return gyros, attitudes, list(_GYROS) + attitudes


def _refuse_constant_gyros(mans, gyros):
    """A gyro that reads a constant in every record has no scale factor to find."""
    still = [f"lambda_{c}" for c in gyros
             if all(np.ptp(m[c]) <= 1e-12 + 1e-9 * np.max(np.abs(m[c])) for m in mans)]
    if still:
        raise IdentifiabilityError(
            "singular information matrix: the record does not determine "
            + ", ".join(still) + " (no motion on that axis: the gyro reads a constant); "
            "restrict gyros= or use another maneuver", params=still)


def _covariances(problem, th, v, S, R, M):
    """The three covariance estimates of ``covariance=``, by name."""
    Minv = np.linalg.inv(M)
    cov_cr = 0.5 * (Minv + Minv.T)
    covs = {"cramer-rao": cov_cr}
    Q = {"colored": np.zeros_like(M), "morelli-klein": np.zeros_like(M)}
    start = 0
    for sgm in problem.segments:
        n = sgm.t.size
        sl = slice(start, start + n)
        start += n
        q_dc = _random_walk_intensity(sgm, th, problem)
        Q["colored"] += _increment_information(S[:, sl], v[:, sl], R, q_dc, sgm.dt,
                                               2.0 / (n * sgm.dt))
        Q["morelli-klein"] += _morelli_klein_information(S[:, sl], v[:, sl], R)
    for key, Qk in Q.items():
        c = cov_cr @ Qk @ cov_cr
        covs[key] = 0.5 * (c + c.T)
    return covs


def _check_attitude_errors(problem, cov_all):
    """Refuse (|r| > 0.999) or warn about (|r| > 0.9) attitude-error correlations."""
    names = problem.names
    se_all = np.sqrt(np.diag(cov_all))
    corr = cov_all / np.outer(se_all, se_all)
    pairs = [(names[i], names[j], corr[i, j])
             for i in range(problem.n_gyro, problem.n_main) for j in range(len(names))
             if j != i and abs(corr[i, j]) > _HIGH_CORR]
    if not pairs:
        return
    worst = sorted(pairs, key=lambda p: -abs(p[2]))
    text = ", ".join(f"{a}-{b} {r:+.3f}" for a, b, r in worst[:6])
    if any(abs(r) > _SINGULAR_CORR for *_, r in worst):
        raise IdentifiabilityError(
            "attitude error parameters are not separable from the gyro errors / initial "
            f"attitudes: {text}; use attitude_errors=False",
            params=sorted({p[0] for p in worst}))
    warnings.warn("attitude error parameters are highly correlated: " + text
                  + " (the paper dropped them)", IdentifiabilityWarning, stacklevel=4)


#: The small-angle check warns when the neglected terms would shift a gyro estimate by
#: more than this many (coloured) standard errors ...
_SMALL_ANGLE_SHIFT_SE = 1.0
#: ... unless the residuals reject the full kinematics by this many standard errors.
_SMALL_ANGLE_REJECT_SE = 2.0
#: Columns the neglected terms of Eqs. 6-8 need (psi enters no attitude rate).
_SMALL_ANGLE_COLUMNS = ("p", "q", "r", "phi", "theta")


def _neglected_terms(problem, mans, th):
    """What the linear kinematics leave out, integrated: (n_att, N_total) rad, or None.

    For each fitted attitude, the integral from the start of each segment of
    the full Euler-angle rate (Eqs. 6-8) minus the linear one (Eqs. 9-11),
    both from the corrected rates (the gyros as the fit used them, with the
    estimated errors removed) and the *measured* phi, theta.  None when a
    column it needs is missing or not finite.
    """
    out = []
    for s, m in zip(problem.segments, mans):
        if any(c not in m.columns for c in _SMALL_ANGLE_COLUMNS):
            return None
        w = np.vstack([s.g[c] if c in s.g else m[c] for c in _GYROS]).astype(float)
        for i, c in enumerate(problem.gyros):
            k = _GYROS.index(c)
            w[k] = (w[k] - th[2 * i + 1]) / (1.0 + th[2 * i])
        att = np.vstack([m["phi"], m["theta"], np.zeros(w.shape[1])])
        with np.errstate(all="ignore"):
            e = _euler_rates(att.T, w.T).T - w
        rows = [_ATTITUDES.index(a) for a in s.attitudes]
        out.append(_cumulative_integral(e[rows], s.dt))
    E = np.concatenate(out, axis=1)
    return E if np.all(np.isfinite(E)) else None


def _check_small_angles(problem, mans, th, v, S, R, M, cov_colored):
    """Warn when the linear kinematics bias the gyro estimates beyond their standard errors.

    The test of the module docstring's "Small-angle kinematics": the first-
    order shift ``d = M^-1 S' R^-1 E`` of the gyro errors by the neglected
    terms ``E`` (:func:`_neglected_terms`) against the coloured standard
    errors ``cov_colored``, and the amplitude ``alpha`` of ``E`` in the
    residuals ``v``, estimated jointly with the parameters, with the
    coloured-residual standard error of :func:`_increment_information`.
    ``S`` (n_att, N, P), ``R`` and ``M`` are the linear fit's sensitivities,
    residual variances and information matrix at ``th``.
    """
    E = _neglected_terms(problem, mans, th)
    if E is None:
        return
    n = problem.n_gyro
    W = 1.0 / R
    d = np.linalg.solve(M, np.einsum("jnp,jn->p", S, E * W[:, None]))[:n]
    se = np.sqrt(np.diag(cov_colored))[:n]
    ratio = np.abs(d) / se
    if not ratio.max() > _SMALL_ANGLE_SHIFT_SE:
        return
    Sa = np.concatenate([S, E[:, :, None]], axis=2)
    try:
        row = np.linalg.inv(np.einsum("jpq,j->pq", np.swapaxes(Sa, 1, 2) @ Sa, W))[-1]
    except np.linalg.LinAlgError:        # E inside the parameters' span: no telling
        alpha = se_alpha = math.nan
    else:
        alpha = float(row @ np.einsum("jnp,jn->p", Sa, v * W[:, None]))
        Sc = (Sa @ row)[:, :, None]      # the sensitivity whose score is alpha's
        q = 0.0
        start = 0
        for sgm in problem.segments:
            sl = slice(start, start + sgm.t.size)
            start += sgm.t.size
            q += _increment_information(Sc[:, sl], v[:, sl], R,
                                        _random_walk_intensity(sgm, th, problem), sgm.dt,
                                        2.0 / (sgm.t.size * sgm.dt))[0, 0]
        se_alpha = math.sqrt(q)
        if 1.0 - alpha > _SMALL_ANGLE_REJECT_SE * se_alpha:
            return
    names = problem.names
    units = {k: "" if u == "-" else " " + u for k, u in _param_units(names[:n]).items()}
    worst = [i for i in np.argsort(-ratio) if ratio[i] > _SMALL_ANGLE_SHIFT_SE][:3]
    shifts = ", ".join(f"{names[i]} by {d[i]:+.3g}{units[names[i]]}" for i in worst)
    ses = ", ".join(f"{ratio[i]:.1f}" for i in worst)
    phi, theta = (max(float(np.rad2deg(np.max(np.abs(m[a])))) for m in mans)
                  for a in ("phi", "theta"))
    warnings.warn(
        f"{', '.join(m.name for m in mans)}: linear (small-angle) kinematics at |phi| up to "
        f"{phi:.1f} deg, |theta| up to {theta:.1f} deg: the terms they neglect shift {shifts} "
        f"({ses} standard errors), and the residuals "
        + (f"do not rule those terms out (they hold {alpha:.2f} +- {se_alpha:.2f} of them; 0 "
           "if the small-angle kinematics held): " if math.isfinite(alpha) else
           "cannot tell whether those terms are there: ")
        + "use kinematics='nonlinear' (--kinematics nonlinear)", CompatibilityWarning, stacklevel=4)


def _reconstructions(problem, th, mans, attitudes):
    """Measured and reconstructed attitudes, and their differences, per segment."""
    sims = problem.simulate(th[None])
    segments = problem.segments
    frames, rframes = [], []
    for s, y, m in zip(segments, sims, mans):
        meas = s.measured()
        cols = [c for a in attitudes for c in (f"{a}_measured", f"{a}_reconstructed")]
        both = np.empty((len(s.t), 2 * len(attitudes)))
        both[:, 0::2] = np.asarray(meas[:len(attitudes)], float).T
        both[:, 1::2] = y[0, :len(attitudes)].T
        idx = axis_index(s.t + m.t[0], "t")
        frames.append(pd.DataFrame(both, index=idx, columns=labels(cols)))
        rframes.append(pd.DataFrame(both[:, 0::2] - both[:, 1::2], index=idx,
                                    columns=labels(attitudes)))
    if len(segments) == 1:
        return frames[0], rframes[0]
    keys = [s.name for s in segments]
    return (pd.concat(frames, keys=keys, names=["segment", "t"]),
            pd.concat(rframes, keys=keys, names=["segment", "t"]))


@single_blas_thread
def estimate_compatibility(maneuver, *, kinematics="linear", gyros=None,
                           attitude_errors=False, smooth_gyros=False,
                           covariance="colored", max_iter=50, tol=1e-6):
    """Estimate gyro scale factors and biases by output error (Table 1).

    Parameters
    ----------
    maneuver : sidlib.io.Maneuver or sequence of Maneuver
        Record(s) with gyros ``p, q, r`` [rad/s] and attitudes ``phi, theta,
        psi`` [rad].  Several maneuvers share the gyro errors and have their
        own initial attitudes.
    kinematics : {"linear", "nonlinear"}
        Eqs. 9-11/24-26 (each gyro against its own attitude) or Eqs. 6-8
        (all three gyros and attitudes needed).
    gyros : sequence of {"p", "q", "r"}, optional
        Gyros whose errors are estimated; default every gyro present (with
        linear kinematics only those with their attitude are used).
    attitude_errors : bool
        Also estimate a scale factor and bias on each attitude (Eq. 12 on
        the attitudes).  They are unidentifiable with linear kinematics
        (IdentifiabilityError) and usually nearly so with nonlinear
        kinematics (IdentifiabilityWarning with the correlations), as the
        paper found.
    smooth_gyros : bool
        Fourier-smooth the gyros first (:func:`sidlib.transforms.smooth`),
        the paper's repeat.
    covariance : {"colored", "morelli-klein", "cramer-rao"}
        What ``std_errors`` are.  ``"colored"`` (default): the sandwich
        M⁻¹QM⁻¹ with Q from the spectrum of the residual *increments*
        (stationary even though the residuals are a random walk) and, below
        2/T, the random-walk intensity implied by the gyro noise floor --
        the one choice that matched Monte Carlo scatter for both the scale
        factors and the biases.  ``"morelli-klein"``: the classical
        coloured-residual correction on the residuals themselves (right for
        the scale factors, 3-4x too small for the biases).
        ``"cramer-rao"``: the plain bounds quoted by the paper (5-40x too
        small here).
    max_iter : int
        Maximum Gauss-Newton iterations.
    tol : float
        Convergence: relative change of the cost between iterations.

    Returns
    -------
    CompatibilityResult

    Raises
    ------
    ManeuverError
        A missing column (named), a record too short, NaN/Inf samples.
    IdentifiabilityError
        The information matrix is singular (e.g. attitude errors with linear
        kinematics, a gyro without motion); ``.params`` names the culprits.

    Warns
    -----
    SaturationWarning
        Gyro samples at the range limit (the record's ``gyro_range_dps``),
        or, with no range declared, flat at a gyro's extreme value (see
        :func:`sidlib.io.find_saturation`); with their count and rows.
    IdentifiabilityWarning
        Attitude error parameters correlated above 0.9 with gyro errors.
    ConvergenceWarning
        ``max_iter`` reached without meeting ``tol``.
    CompatibilityWarning
        Linear kinematics on a record whose attitudes are large enough for
        the neglected terms of Eqs. 6-8 to shift a gyro estimate by more
        than its standard error, and whose residuals do not rule those
        terms out: use ``kinematics="nonlinear"`` (the test is in the
        module docstring, "Small-angle kinematics").

    Every sidlib warning raised is also kept, as text, in the result's
    ``warnings``.

    Notes
    -----
    Implements Sec. VI.B of the paper (Eqs. 6-12, 24-26): the time-domain
    maximum-likelihood output-error method with the modified
    Newton-Raphson (Gauss-Newton) iteration, the noise covariance R
    re-estimated from the residuals at each iteration, the initial
    attitudes as nuisance parameters.  Gyros integrate with a
    piecewise-cubic rule (linear kinematics) or RK4 with cubic-interpolated
    rates (nonlinear), so that the integration error does not masquerade as
    a scale factor.  ``psi`` is unwrapped before use.  Sensitivities are
    central differences, all perturbations simulated in one vectorised pass.

    Examples
    --------
    >>> import numpy as np, sidlib as sid
    >>> rng = np.random.default_rng(0)
    >>> t = np.arange(0, 20, 0.01)
    >>> theta = np.deg2rad(5) * np.sin(2 * np.pi * 0.3 * t) ** 3
    >>> q = np.gradient(theta, 0.01, edge_order=2)
    >>> q_m = 1.05 * q + 0.002 + np.deg2rad(0.05) * rng.standard_normal(t.size)
    >>> m = sid.Maneuver.from_arrays(t, {"q": q_m, "theta": theta}, axis="pitch")
    >>> res = estimate_compatibility(m)
    >>> res.params.round(3).to_dict()
    {'lambda_q': 0.05, 'b_q': 0.002}
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fields = _estimate_compatibility(maneuver, kinematics=kinematics, gyros=gyros,
                                         attitude_errors=attitude_errors,
                                         smooth_gyros=smooth_gyros, covariance=covariance,
                                         max_iter=max_iter, tol=tol)
    kept = []
    for w in caught:
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno, source=w.source)
        text = str(w.message)
        if w.category.__module__ == _OWN_WARNINGS_MODULE and text not in kept:
            kept.append(text)
    return CompatibilityResult(**fields, warnings=tuple(kept))


#: Where sidlib's own warning classes live: those are kept in a result's ``warnings``.
_OWN_WARNINGS_MODULE = ConvergenceWarning.__module__


def _estimate_compatibility(maneuver, *, kinematics, gyros, attitude_errors, smooth_gyros,
                            covariance, max_iter, tol):
    """:func:`estimate_compatibility`'s work: the fields of its result (but ``warnings``)."""
    _check_options(kinematics, covariance, max_iter, tol)
    mans = _as_segments(maneuver)
    gyros, attitudes, needed = _channels(mans[0], gyros, kinematics)
    for m in mans:
        _validate(m, needed)
    _refuse_constant_gyros(mans, gyros)
    names = [m.name for m in mans]
    if len(set(names)) != len(names):
        names = [f"{n}#{i}" for i, n in enumerate(names)]
    segments = [_Segment(m, gyros, attitudes, kinematics, smooth_gyros, n)
                for m, n in zip(mans, names)]
    problem = _Problem(segments, gyros, attitude_errors)
    if attitude_errors and kinematics == "linear":
        att_names = [n for n in problem.names[problem.n_gyro:problem.n_main]]
        raise IdentifiabilityError(
            "attitude scale factors and biases are not identifiable with linear kinematics: "
            "(1 + lambda_att) multiplies the whole reconstruction exactly as 1/(1 + lambda_gyro) "
            "and b_att adds to the initial attitude (correlations of exactly +-1); use "
            "attitude_errors=False, or kinematics='nonlinear'", params=att_names)

    th, v, S, R, M, converged, iters, cost = _fit(problem, int(max_iter), float(tol))
    if not converged:
        warnings.warn(f"compatibility check stopped after {iters} iterations without meeting "
                      f"tol={tol:g}", ConvergenceWarning, stacklevel=3)
    covs = _covariances(problem, th, v, S, R, M)
    cov_all = covs[covariance]
    cov_cr = covs["cramer-rao"]
    names = problem.names
    k = problem.n_main
    main = names[:k]
    se_all = np.sqrt(np.diag(cov_all))
    # shared Index objects and 2-D blocks: building an Index from a list of names
    # costs more than the small arrays inside (results.labels)
    idx = labels(main)
    params = pd.Series(th[:k], index=idx, dtype=float)
    se = pd.Series(se_all[:k], index=idx)
    cov = pd.DataFrame(cov_all[:k, :k], index=idx, columns=idx)
    cr = pd.Series(np.sqrt(np.diag(cov_cr))[:k], index=idx)
    se_methods = pd.DataFrame(np.array([np.sqrt(np.diag(covs[key]))[:k]
                                        for key in _COVARIANCES]).T,
                              index=idx, columns=labels(_COVARIANCES))
    nuis = pd.DataFrame(np.array([th[k:], se_all[k:]], dtype=float).T, index=labels(names[k:]),
                        columns=labels(("estimate", "std_error")))
    if attitude_errors:
        _check_attitude_errors(problem, cov_all)
    if kinematics == "linear":
        _check_small_angles(problem, mans, th, v, S, R, M, covs["colored"])

    att_df, res_df = _reconstructions(problem, th, mans, attitudes)
    gyro_noise = [float(np.sqrt(np.mean([s.gyro_noise[_GYRO_OF[a]] ** 2 for s in segments])))
                  if _GYRO_OF[a] in segments[0].gyro_noise else np.nan for a in attitudes]
    # one 2-D block with shared labels: a frame from a dict of columns costs ~0.2 ms
    noise = pd.DataFrame(np.column_stack([gyro_noise, np.sqrt(R)]),
                         index=labels(attitudes, name="attitude"),
                         columns=labels(("gyro_noise_rad_s", "residual_rms_rad")))
    truth = {}
    for m in mans:
        tr = m.truth
        nested = tr.get("gyro_errors") if isinstance(tr.get("gyro_errors"), dict) else {}
        for n in main:
            if n in tr:
                truth[n] = float(tr[n])
            elif n in nested:
                truth[n] = float(nested[n])
        break
    return dict(
        params=params, std_errors=se, cov=cov, cr_std_errors=cr,
        std_errors_by_method=se_methods, nuisance=nuis,
        converged=bool(converged), iterations=int(iters), cost=float(cost),
        kinematics=kinematics, covariance=covariance, attitudes=att_df, residuals=res_df,
        noise=noise, reference={"truth": pd.Series(list(truth.values()), index=labels(truth),
                                             dtype=float)} if truth else {},
        units=_param_units(main), smooth_gyros=bool(smooth_gyros),
        maneuvers=tuple(m.name for m in mans))


#: Parameters a compatibility document may hold besides the gyro corrections
#: (the attitude error model): known, but not applied to the gyros.
_ATTITUDE_PARAMS = tuple(f"{k}_{a}" for a in _ATTITUDES for k in ("lambda", "b"))


def _correction_value(key, v, where):
    val = v.get("estimate") if isinstance(v, dict) else v
    if isinstance(val, bool) or not isinstance(val, (int, float, np.floating, np.integer)) \
            or not math.isfinite(float(val)):
        raise ManeuverError(f"gyro correction {key!r} is not a finite number: {v!r}",
                            file=where, column=key)
    return float(val)


def _read_corrections(source):
    """Gyro corrections ``{lambda_<g>, b_<g>: value}`` from any compat source.

    ``source``: a :class:`CompatibilityResult`, a pandas Series or dict (a
    ``sidlib compat --json`` document or a plain ``{name: value}`` map), that
    JSON as text, or the path of such a file.  A file or text must be a JSON
    object; a document's unknown parameters, a plain map's unknown keys and
    non-numeric values are :class:`ManeuverError` naming the file and key.
    """
    if isinstance(source, CompatibilityResult):
        return {k: float(v) for k, v in source.params.items() if k in GYRO_PARAMS}
    where = None
    text = isinstance(source, str) and source.lstrip()[:1] in ("{", "[")
    if isinstance(source, (str, os.PathLike)) and not text:
        where = pathlib.Path(source)
        try:
            source = where.read_bytes().decode("utf-8")
        except FileNotFoundError:
            raise ManeuverError("compatibility file not found", file=where) from None
        except IsADirectoryError:
            raise ManeuverError("is a folder, not a compatibility JSON file", file=where) from None
        except UnicodeDecodeError as e:
            raise ManeuverError(f"not a UTF-8 text file (byte {e.start}): a compatibility "
                                "JSON file expected", file=where) from None
    if isinstance(source, str):
        try:
            source = json.loads(source)
        except json.JSONDecodeError as e:
            raise ManeuverError(f"not valid JSON ({e.msg}, line {e.lineno})", file=where,
                                ) from None
        if not isinstance(source, dict):
            raise ManeuverError("a compatibility file must be a JSON object of gyro "
                                "corrections (e.g. the output of 'sidlib compat --json'), "
                                f"got a JSON {type(source).__name__}", file=where)
    if isinstance(source, pd.Series):
        source = source.to_dict()
    if not isinstance(source, dict):
        raise TypeError("compat must be a CompatibilityResult, a dict, a pandas Series or a "
                        f"path to a JSON file, got {type(source).__name__}")
    if "corrections" in source or "params" in source:
        key = "corrections" if "corrections" in source else "params"
        known = GYRO_PARAMS + (() if key == "corrections" else _ATTITUDE_PARAMS)
        params = source[key]
        if not isinstance(params, dict):
            raise ManeuverError(f"{key!r} must be a map of parameter name to value",
                                file=where, column=key)
    else:
        known, params = GYRO_PARAMS, source
    out = {}
    for k, v in params.items():
        if k not in known:
            raise ManeuverError(f"{k!r} is not a gyro correction (expected "
                                f"{', '.join(GYRO_PARAMS)}): not a compatibility result?",
                                file=where, column=k)
        if k in GYRO_PARAMS:
            out[k] = _correction_value(k, v, where)
    if not out:
        raise ManeuverError("no gyro parameters (lambda_p, b_p, ...) in the compatibility data",
                            file=where)
    return out


def apply_compatibility(maneuver, compat):
    """Correct a maneuver's gyros with estimated errors: (y_m - b)/(1 + lambda).

    Parameters
    ----------
    maneuver : sidlib.io.Maneuver
        Record to correct (not modified).
    compat : CompatibilityResult, dict, pandas.Series, str or path-like
        The result, its :meth:`~CompatibilityResult.to_dict` document (or a
        plain ``{name: value}`` dict), that document as JSON text, or the
        path of a ``sidlib compat --json`` file.  A gyro given only one of
        ``lambda_`` and ``b_`` takes 0 for the other.

    Returns
    -------
    sidlib.io.Maneuver
        A copy with corrected ``p, q, r`` [rad/s]; ``meta["compat"]`` records
        the values applied.

    Raises
    ------
    ManeuverError
        A file that cannot be read, no gyro parameters, or a gyro that is
        not in the record.

    Examples
    --------
    >>> import numpy as np, sidlib as sid
    >>> t = np.arange(0, 1, 0.01)
    >>> m = sid.Maneuver.from_arrays(t, {"q": 0 * t + 0.012}, axis="pitch")
    >>> c = apply_compatibility(m, {"lambda_q": 0.2, "b_q": 0.0})
    >>> round(float(c["q"][0]), 6)
    0.01
    """
    vals = _read_corrections(compat)
    columns = maneuver.columns
    corrected = {}
    applied = {}
    for c in _GYROS:
        lam, b = vals.get(f"lambda_{c}"), vals.get(f"b_{c}")
        if lam is None and b is None:
            continue
        if c not in columns:
            raise ManeuverError(f"cannot correct gyro {c!r}: not in the record",
                                file=getattr(maneuver, "path", None), column=c)
        lam = 0.0 if lam is None else lam
        b = 0.0 if b is None else b
        if not 1.0 + lam > 0:
            raise ManeuverError(f"scale factor error lambda_{c} = {lam} makes 1 + lambda <= 0",
                                column=f"lambda_{c}")
        corrected[c] = (maneuver[c] - b) / (1.0 + lam)
        applied[f"lambda_{c}"], applied[f"b_{c}"] = lam, b
    # on the maneuver's arrays when it has them (no DataFrame built and copied)
    return maneuver._with_columns(corrected, compat=applied)
