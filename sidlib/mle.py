"""Maximum-likelihood core: modified Newton–Raphson for the ML cost.

The neutral numerical core below both :mod:`sidlib.compat` and
:mod:`sidlib.estimation`.  Every estimator there reduces to one problem: find the
free parameters θ that minimise the maximum-likelihood cost

    J(θ) = Σ_k v_k(θ)^H S_vv^{-1} v_k(θ) + N ln|S_vv|          (Eq. 17)

for residuals v_k (real in the time domain, complex in the frequency domain)
with the diagonal noise matrix S_vv re-estimated from the residuals (Eq. 21).
:func:`minimize_ml` does this with the modified Newton–Raphson (Gauss–Newton)
step of Eqs. 22–23, safeguarded by a Levenberg–Marquardt damping that is only
switched on when a full step fails to lower the cost.  It handles bounds by
projection, sensitivities given analytically or by (batched) finite
differences, convergence on the relative change of the cost (the paper's
rule), divergence and non-convergence (reported, with a
:class:`~sidlib.exceptions.ConvergenceWarning`), and singular information
matrices (reported with the parameters responsible, never inverted).

The bounds of time-domain fits with coloured residuals come from
:func:`autoregressive_residual_covariance` (a vector autoregression of the
residuals and a bootstrap correction for the power the fit absorbs, what
tdoe reports) or :func:`colored_residual_covariance` (Morelli & Klein's
lag-window sum, optimistic by up to 1.6 on the yaw rig model under gusts:
see :mod:`sidlib.estimation.time_domain`).

References
----------
Klein, V. and Morelli, E. A., *Aircraft System Identification: Theory and
Practice*, AIAA, 2006, ch. 6 (output error, modified Newton–Raphson) and
ch. 7 (frequency domain).  Morelli, E. A. and Klein, V., "Accuracy of
aerodynamic model parameters estimated from flight test data", J. Guidance,
Control, and Dynamics 20(1), 1997 (coloured residuals).  den Haan, W. J. and
Levin, A. T., "A practitioner's guide to robust covariance matrix
estimation", Handbook of Statistics 15, 1997 (VARHAC).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from ._lazy import lazy_module
from ._threads import one_blas_thread
from .exceptions import (
    ConvergenceWarning,
    EstimationError,
    IdentifiabilityError,
    IdentifiabilityWarning,
)
from .models.discrete import discretise, propagate

# scipy costs ~0.3 s of import: loaded when a banded solve first runs (issue 12)
scipy = lazy_module("scipy", "scipy.linalg")

__all__ = [
    "MLFit",
    "MLProblem",
    "autoregressive_residual_covariance",
    "block_residual_covariance",
    "colored_residual_covariance",
    "covariance",
    "estimate_noise",
    "finite_difference_jacobian",
    "information_matrix",
    "kernel_residual_covariance",
    "larger_covariance",
    "minimize_ml",
    "ml_cost",
    "process_noise_residual_covariance",
    "spectral_residual_covariance",
    "trim_offset_covariance",
]

_COND_LIMIT = 1e12       # reciprocal condition of the scaled information matrix


@dataclass
class MLProblem:
    """A residual function of the free parameters, for :func:`minimize_ml`.

    Parameters
    ----------
    residuals : callable
        ``residuals(thetas) -> v`` with ``thetas`` of shape (B, n_p) (a batch
        of parameter vectors) and ``v`` of shape (B, n_out, N), real or
        complex: measured minus model.
    jacobian : callable, optional
        ``jacobian(theta) -> (v, dv)`` with ``v`` (n_out, N) and ``dv``
        (n_out, N, n_p) the analytic derivative of the residuals.  When
        absent, central finite differences of ``residuals`` are used, all
        perturbed parameter sets in one batch.
    names : list of str
        Parameter names (for messages and identifiability reports).
    lower, upper : array_like, optional
        Bounds; steps are projected onto them.
    typical : array_like, optional
        Typical magnitudes, setting finite-difference steps where θ ≈ 0.
    fd_step : float
        Relative finite-difference step.
    complex_residuals : bool
        Whether the residuals are complex (frequency domain): the information
        matrix then carries the factor 2 of circular complex Gaussian noise.
    info_scale : float
        Factor on the information matrix (default 1).  The frequency-domain
        estimators leave it at 1 and account for the correlation of
        neighbouring frequencies exactly afterwards
        (:func:`kernel_residual_covariance`).
    """

    residuals: callable
    names: list
    jacobian: callable = None
    lower: np.ndarray = None
    upper: np.ndarray = None
    typical: np.ndarray = None
    fd_step: float = 1e-5
    complex_residuals: bool = False
    info_scale: float = 1.0

    def __post_init__(self):
        n = len(self.names)
        self.lower = np.full(n, -np.inf) if self.lower is None else np.asarray(self.lower, float)
        self.upper = np.full(n, np.inf) if self.upper is None else np.asarray(self.upper, float)
        self.typical = (np.full(n, 1e-2) if self.typical is None
                        else np.maximum(np.abs(np.asarray(self.typical, float)), 1e-12))

    def steps(self, theta):
        """Finite-difference steps for each parameter at ``theta``."""
        return self.fd_step * np.maximum(np.abs(theta), self.typical)

    def evaluate(self, theta, *, jac=True):
        """Residuals (n_out, N) and, when asked, their derivative (n_out, N, n_p)."""
        if not jac:
            return self.residuals(theta[None, :])[0], None
        if self.jacobian is not None:
            return self.jacobian(theta)
        return finite_difference_jacobian(self.residuals, theta, self.steps(theta))


def finite_difference_jacobian(residuals, theta, h):
    """Central-difference derivative of a batched residual function.

    Parameters
    ----------
    residuals : callable
        ``residuals(thetas (B, n_p)) -> (B, n_out, N)``.
    theta : ndarray, shape (n_p,)
        Point of evaluation.
    h : ndarray, shape (n_p,)
        Steps (units of each parameter).

    Returns
    -------
    v : ndarray, shape (n_out, N)
        Residuals at ``theta``.
    dv : ndarray, shape (n_out, N, n_p)
        Derivative of the residuals.

    Notes
    -----
    All ``2 n_p + 1`` parameter sets are evaluated in one call, so a model
    written in numpy broadcast style integrates them together.
    """
    n = theta.size
    batch = np.repeat(theta[None, :], 2 * n + 1, axis=0)
    idx = np.arange(n)
    batch[1 + idx, idx] += h
    batch[1 + n + idx, idx] -= h
    v = residuals(batch)
    dv = (v[1:n + 1] - v[n + 1:]) / (2.0 * h)[:, None, None]
    return v[0], np.moveaxis(dv, 0, -1)


def _weighted_normal(v, dv, w):
    """Gauss–Newton pieces: H = Re Σ G^H W G and g = Re Σ G^H W v.

    One BLAS product of ``[G v]`` (rows scaled by ``√w``) with itself gives
    both: on the few hundred residuals of a frequency-domain fit a product of
    a (n_out N, n_p + 1) matrix is ~15 µs where the two einsums took ~55 µs
    (issue 12); the sums are the same to rounding.  Real residuals (the
    time-domain fits) keep the einsums: fem's roll optimum sits at a rounding
    floor, and the BLAS order of the sums moved its standard errors by 5e-6
    relative (``benchmarks/accuracy_snapshot.py`` allows 1e-6).
    """
    # v (n_out, N), dv (n_out, N, n_p), w (n_out,)
    if not np.iscomplexobj(dv):
        gw = dv * w[:, None, None]
        H = np.real(np.einsum("onp,onq->pq", gw.conj(), dv))
        g = np.real(np.einsum("onp,on->p", gw.conj(), v))
        return H, g
    n_out, N, n_p = dv.shape
    a = np.empty((n_out, N, n_p + 1), dtype=np.result_type(dv, v))
    a[..., :n_p] = dv
    a[..., n_p] = v
    a *= np.sqrt(w)[:, None, None]
    a = a.reshape(n_out * N, n_p + 1)
    M = (a.T.conj() if np.iscomplexobj(a) else a.T) @ a
    M = M.real
    return M[:n_p, :n_p], M[:n_p, n_p].copy()


def _power(v):
    """Σ_k |v_k|² per output, (n_out,): one pass (a real view of complex residuals)."""
    if np.iscomplexobj(v):
        if v.flags.c_contiguous:
            x = v.view(v.real.dtype)           # re, im interleaved along the last axis
        else:
            x = np.abs(v)
    else:
        x = v
    return np.einsum("...n,...n->...", x, x)


def _noise_from_power(pw, N, floor=1e-300):
    """:func:`estimate_noise` from the per-output powers :func:`_power` of the residuals."""
    s = pw / N
    return np.maximum(s, floor + 1e-14 * max(float(s.max()), 0.0))


def estimate_noise(v, floor=1e-300):
    """Diagonal S_vv from residuals: mean |v|² per output (Eq. 21, divided by N).

    Parameters
    ----------
    v : ndarray (n_out, N), real or complex
        Residuals.
    floor : float
        Smallest variance returned (keeps ``ln|S|`` finite for a perfect fit).

    Returns
    -------
    ndarray (n_out,)
    """
    s = np.mean(np.abs(v) ** 2, axis=-1)
    return np.maximum(s, floor + 1e-14 * max(float(np.max(s)), 0.0))


def ml_cost(v, s):
    """Eq. 17: Σ v^H S^-1 v + N ln|S| for diagonal S (``s`` per output).

    Parameters
    ----------
    v : ndarray (n_out, N), real or complex
        Residuals.
    s : ndarray (n_out,)
        Diagonal of S_vv.

    Returns
    -------
    float
    """
    N = v.shape[-1]
    return float(np.sum(np.abs(v) ** 2 / s[:, None]) + N * np.sum(np.log(s)))


def information_matrix(dv, s, *, complex_residuals=False, info_scale=1.0):
    """Fisher information M = c Re Σ_k G_k^H S^-1 G_k of the free parameters.

    Parameters
    ----------
    dv : ndarray, shape (n_out, N, n_p)
        Residual sensitivities.
    s : ndarray, shape (n_out,)
        Noise variances (time domain) or E|ṽ|² per output (frequency domain).
    complex_residuals : bool
        ``c = 2`` for circular complex residuals (independent real and
        imaginary parts of variance s/2 each), else ``c = 1``.
    info_scale : float
        Extra factor (fraction of statistically independent frequencies).

    Returns
    -------
    ndarray, shape (n_p, n_p)
    """
    # one BLAS product of the rows scaled by 1/√s (the einsum over outputs and
    # samples took ~4x as long on a frequency-domain fit; issue 12)
    n_out, N, n_p = dv.shape
    a = (dv * (1.0 / np.sqrt(s))[:, None, None]).reshape(n_out * N, n_p)
    M = ((a.T.conj() if np.iscomplexobj(a) else a.T) @ a).real
    return (2.0 if complex_residuals else 1.0) * info_scale * M


def _identifiability(M, names, eig=None):
    """Return (ok, responsible names, reciprocal condition) of a scaled M.

    ``eig``, a list, receives the scaling and eigendecomposition ``(d, w, V)``
    of ``M / d dᵀ`` when M is fine (:func:`covariance` inverts with them).
    """
    d = np.sqrt(np.clip(np.diag(M), 0, None))
    dead = [names[i] for i in range(len(names)) if not d[i] > 0 or not np.isfinite(d[i])]
    if dead:
        return False, dead, 0.0
    Ms = M / np.outer(d, d)
    w, V = np.linalg.eigh(Ms)
    rcond = w[0] / w[-1] if w[-1] > 0 else 0.0
    if rcond > 1.0 / _COND_LIMIT:
        if eig is not None:
            eig.extend((d, w, V))
        return True, [], rcond
    bad = set()
    for k in np.nonzero(w < w[-1] / _COND_LIMIT)[0]:
        vec = np.abs(V[:, k])
        bad |= {names[i] for i in np.nonzero(vec > 0.25 * vec.max())[0]}
    return False, [n for n in names if n in bad], rcond


def covariance(M, names, *, on_singular="raise"):
    """Invert an information matrix, refusing garbage.

    Parameters
    ----------
    M : ndarray, shape (n_p, n_p)
        Information matrix.
    names : list of str
        Parameter names.
    on_singular : {"raise", "warn"}
        On a singular or near-singular matrix raise
        :class:`~sidlib.exceptions.IdentifiabilityError`, or warn
        (:class:`~sidlib.exceptions.IdentifiabilityWarning`) and return NaN
        for the rows and columns of the parameters responsible.

    Returns
    -------
    cov : ndarray, shape (n_p, n_p)
    responsible : list of str
        Parameters that could not be identified (empty when all is well).
    """
    eig = []
    ok, bad, rcond = _identifiability(M, names, eig)
    if ok:
        # the inverse from the eigendecomposition the check made (one LAPACK call
        # fewer; the same to rounding times the condition, <= 1e12 here)
        d, w, V = eig
        return ((V / w) @ V.T) / np.outer(d, d), []
    msg = (f"information matrix is singular or nearly so (reciprocal condition "
           f"{rcond:.1e}); the data cannot separate: {', '.join(bad)}. Fix some of "
           "them or use a richer input.")
    if on_singular == "raise":
        raise IdentifiabilityError(msg, params=bad)
    warnings.warn(msg, IdentifiabilityWarning, stacklevel=3)
    keep = [i for i, n in enumerate(names) if n not in bad]
    cov = np.full(M.shape, np.nan)
    if keep:
        sub = M[np.ix_(keep, keep)]
        ok2, _, _ = _identifiability(sub, [names[i] for i in keep])
        if ok2:
            cov[np.ix_(keep, keep)] = np.linalg.inv(sub)
    return cov, bad


def _auto_lag(v):
    """Largest lag needed: 6x the lag where every residual autocorrelation has decayed."""
    from scipy.signal import fftconvolve  # scipy.signal pulls in scipy.stats etc. (~0.8 s): load when used
    n_out, N = v.shape
    L = 1
    for o in range(n_out):
        x = v[o] - v[o].mean()
        c = fftconvolve(x[::-1], x, mode="full")[N - 1:]
        if c[0] <= 0:
            continue
        rho = c / c[0]
        below = np.nonzero(np.abs(rho) < 0.05)[0]
        L = max(L, int(below[0]) if below.size else N // 4)
    return int(min(6 * L, N // 4))


def colored_residual_covariance(v, dv, s, M_inv, *, max_lag="auto", taper="bartlett"):
    """Cramér–Rao covariance corrected for coloured (autocorrelated) residuals.

    Computes ``M⁻¹ [Σ_i Σ_j G_iᵀ S⁻¹ R_vv(i−j) S⁻¹ G_j] M⁻¹`` (Morelli & Klein
    1997; Klein & Morelli 2006, sec. 6.5) with ``R_vv`` the sample auto- and
    cross-correlation of the time-domain residuals.

    Parameters
    ----------
    v : ndarray, shape (n_out, N)
        Residuals at the estimate.
    dv : ndarray, shape (n_out, N, n_p)
        Residual sensitivities at the estimate.
    s : ndarray, shape (n_out,)
        Noise variances used in the fit (S_vv diagonal).
    M_inv : ndarray, shape (n_p, n_p)
        Conventional Cramér–Rao covariance, the inverse of Σ Gᵀ S⁻¹ G.
    max_lag : "auto", int or None
        Largest lag kept.  ``None`` keeps all lags with the unbiased
        autocorrelation, exactly as in Morelli & Klein (and SIDPAC's
        ``colores``).  ``"auto"`` (default) keeps six times the lag at
        which every residual autocorrelation has fallen below 0.05 (at most
        N/4).
    taper : {"bartlett", None}
        With a lag limit, weight lag ``k`` by ``1 − |k|/(L+1)`` and use the
        biased autocorrelation (the Newey–West form), which keeps the
        covariance positive semi-definite.

    Returns
    -------
    ndarray, shape (n_p, n_p)
        The corrected covariance.

    Notes
    -----
    With all lags and the unbiased autocorrelation the double sum collapses
    for a constant sensitivity (an output bias) to ``(Σ v)² = 0``, because
    the fitted residuals have zero mean, and can come out negative; the
    tapered, truncated default avoids that and is what the Monte Carlo test
    validates.

    The same identity makes every lag-window estimate low when the
    residual's correlated power sits where the sensitivities are (the fit
    absorbs it): on the yaw rig model under 0.5 s gusts this bound is
    0.58–0.73 of the scatter for n_r, n_zeta and tau_zeta, whatever the lag
    (the automatic one already reaches N/4 there).  tdoe therefore reports
    :func:`autoregressive_residual_covariance`; this one stays for
    comparison and for fem's whitened innovations.
    """
    from scipy.signal import fftconvolve  # scipy.signal pulls in scipy.stats etc. (~0.8 s): load when used
    n_out, N = v.shape
    if max_lag is None:
        L, w = N - 1, None
    else:
        L = _auto_lag(v) if max_lag == "auto" else int(min(max_lag, N - 1))
        w = None if taper is None else 1.0 - np.abs(np.arange(-L, L + 1)) / (L + 1.0)
    lags = np.arange(-L, L + 1)
    counts = (N - np.abs(lags)) if (max_lag is None or taper is None) else np.full(lags.size, N)
    gw = dv / s[:, None, None]                   # S^-1 G
    total = np.zeros((dv.shape[-1],) * 2)
    for o in range(n_out):
        for p in range(n_out):
            # R_op(k) = E[v_o(i) v_p(i+k)]
            full = fftconvolve(v[o][::-1], v[p], mode="full")       # lags -(N-1)..N-1
            r = full[N - 1 - L:N + L] / counts
            if w is not None:
                r = r * w
            # Σ_i Σ_j g_o(i) R_op(j-i) g_p(j)^T = Σ_i g_o(i) [Σ_j R(j-i) g_p(j)]
            conv = fftconvolve(r[::-1][:, None], gw[p], mode="full", axes=0)
            conv = conv[L:L + N]                 # Σ_j R(j - i) g_p(j) for i = 0..N-1
            total += gw[o].T @ conv
    total = 0.5 * (total + total.T)
    return M_inv @ total @ M_inv


def _lagged(x, order, first):
    """Targets ``x_k`` and regressors ``[x_{k−1} … x_{k−order}]`` for ``k ≥ first``."""
    N = x.shape[-1]
    Y = np.swapaxes(x[..., first:], -1, -2)
    X = np.concatenate([np.swapaxes(x[..., first - k:N - k], -1, -2)
                        for k in range(1, order + 1)], axis=-1)
    return X, Y


def _var_fit(x, order):
    """Least-squares VAR(``order``) of ``x`` (..., n, N): ``A`` (..., order, n, n), ``Σ_e``.

    By the normal equations (a batch in one call; LAPACK's least squares is
    ~30 times slower here with threaded BLAS on a busy machine), one record
    at a time by ``lstsq`` if they are singular.  In the records' own
    orientation (channels by samples): the regressors of order 1 are a view
    of ``x``, not a copy, and every product takes rows of samples."""
    n, N = x.shape[-2:]
    Yt = x[..., order:]                                              # (..., n, m)
    if order == 1:
        Xt = x[..., :N - 1]
    else:                                                            # lags 1 … order
        Xt = np.concatenate([x[..., order - k:N - k] for k in range(1, order + 1)], axis=-2)
    X = np.swapaxes(Xt, -1, -2)
    try:
        coef = np.linalg.solve(Xt @ X, Xt @ np.swapaxes(Yt, -1, -2))
    except np.linalg.LinAlgError:              # a degenerate record
        XX = X.reshape((-1,) + X.shape[-2:])
        YY = np.swapaxes(Yt, -1, -2).reshape((-1,) + X.shape[-2:-1] + (n,))
        coef = np.stack([np.linalg.lstsq(a, b, rcond=None)[0] for a, b in zip(XX, YY)])
        coef = coef.reshape(X.shape[:-2] + coef.shape[-2:])
    coefT = np.swapaxes(coef, -1, -2)                                # [A_1 … A_order]
    Et = coefT @ Xt
    Et = np.subtract(Yt, Et, out=Et)                                 # in place
    A = coefT.reshape(x.shape[:-2] + (n, order, n))
    return np.swapaxes(A, -3, -2), Et @ np.swapaxes(Et, -1, -2) / Et.shape[-1]


def _var_order(x, max_order):
    """The VAR order of ``x`` (n, N) minimising the BIC (Schwarz), all orders on one sample.

    Every order from one Gram matrix of the longest regression (its leading
    blocks) and its Cholesky factor; order by order
    (:func:`_var_order_by_solves`) when the factorisation fails."""
    n = x.shape[0]
    X, Y = _lagged(x, max_order, max_order)
    m = Y.shape[0]
    XX, XY, YY = X.T @ X, X.T @ Y, Y.T @ Y
    try:
        L = np.linalg.cholesky(XX)
    except np.linalg.LinAlgError:              # a singular leading block: order by order
        return _var_order_by_solves(XX, XY, YY, n, m, max_order)
    # every order from one Cholesky factor: the leading blocks of L factor the leading
    # blocks of XX, so with Z = L⁻¹ XY the order-p fit's explained part XY_kᵀ XX_k⁻¹ XY_k
    # is the sum of the first p row blocks' Z_lᵀ Z_l (one factorisation and one
    # triangular solve instead of a solve per order, ~1.5 ms of the bound; the BIC the
    # same to rounding)
    Z = scipy.linalg.solve_triangular(L, XY, lower=True).reshape(max_order, n, n)
    explained = np.cumsum(np.swapaxes(Z, 1, 2) @ Z, axis=0)           # (max_order, n, n)
    sign, logdet = np.linalg.slogdet((YY - explained) / m)
    k = n * np.arange(1, max_order + 1)
    bic = np.where(sign > 0, logdet, -np.inf) + np.log(m) * n * k / m
    bic[np.isnan(bic)] = np.inf                 # never chosen, as the loop's comparison
    return int(np.argmin(bic)) + 1              # the first of equal ones, as the loop


def _var_order_by_solves(XX, XY, YY, n, m, max_order):
    """:func:`_var_order`'s BIC order by one solve per order, up to the first singular block."""
    best, best_bic = 1, np.inf
    for p in range(1, max_order + 1):
        k = n * p
        try:
            coef = np.linalg.solve(XX[:k, :k], XY[:k])
        except np.linalg.LinAlgError:
            break
        sign, logdet = np.linalg.slogdet((YY - XY[:k].T @ coef) / m)
        bic = (logdet if sign > 0 else -np.inf) + np.log(m) * n * k / m
        if bic < best_bic:
            best, best_bic = p, bic
    return best


def _var_adjoint(A, WG):
    """``u = Ψᵀ WG``: the VAR's impulse response transposed, applied backwards in time.

    ``A`` (..., p, n, n), ``WG`` (..., N, n, n_p); solves ``u_k − Σ_l A_lᵀ
    u_{k+l} = WG_k`` from the end of the record, step by step (written by
    hand: a multivariate IIR filter run backwards, which scipy.signal does
    not do).  The definition for a batch of VARs, and the fall-back of the
    bootstrap's blocked recursion (:func:`_var_boot_meat`; measured: one
    banded solve per record, or all of them end to end, costs more than this
    loop's batched products); one VAR goes through :func:`_var_solve`."""
    p, n = A.shape[-3], A.shape[-1]
    N, n_p = WG.shape[-3], WG.shape[-1]
    At = np.swapaxes(np.swapaxes(A, -1, -2), -3, -2).reshape(A.shape[:-3] + (n, p * n))
    u = np.zeros(WG.shape[:-3] + (N + p, n, n_p))
    flat = u.reshape(WG.shape[:-3] + ((N + p) * n, n_p))
    for k in range(N - 1, -1, -1):
        u[..., k, :, :] = WG[..., k, :, :] + At @ flat[..., (k + 1) * n:(k + 1 + p) * n, :]
    return u[..., :N, :, :]


#: Largest element of ``F^L`` (the companion matrix to the block length) for
#: :func:`_var_boot_meat`'s blocked recursion; a VAR that grows more over one
#: block (an explosive bootstrap fit) goes step by step.
_VAR_BLOCK_MAX_GAIN = 1e2


def _var_boot_meat(A, Se, WG):
    """``Σ_b diag(Σ_k u_bkᵀ Σ_e,b u_bk)``, ``u_b = Φ_b⁻ᵀ WG``: the bootstrap's meat diagonals.

    The quantity of ``_var_meat(_var_adjoint(A, WG), Se, diagonal=True)``
    (the general path, and the fall-back) for a batch of VARs sharing one
    right-hand side, in ~3√N Python steps instead of ``N``.  The record is
    cut into ``nb`` blocks of ``L ≈ √N`` samples, sample ``k = i L + r``
    stored at row ``r``, column block ``i``, so that one batched product
    advances every block at once.  Three passes (written by hand: a blocked
    multivariate IIR filter run backwards, which numpy and scipy do not
    offer; banded LAPACK solves per record cost more, round 5):

    1. each block's first ``p`` rows as if the block ended the record
       (zero carry): one product with the impulse response ``H_m`` of the
       adjoint recursion, ``Σ_m H_m g_{j+m}``, since ``WG`` is shared;
    2. the true block starts from the end, one block per step,
       ``s_i = Y_i + F^L s_{i+1}`` (``F`` the companion matrix of the
       adjoint, ``s_i`` its state ``[u_{iL}; …; u_{iL+p−1}]``);
    3. the recursion inside all blocks at once from those carries, the meat
       summed row by row (the rows stay in cache; ``u`` is never stored).

    ``_var_meat`` of the general path keeps the whole ``u`` (40 records of
    600 samples: ~8 MB) and takes it record by record; here each row
    (~0.3 MB) is summed while it is in cache.

    The same recursion reassociated: equal to the step-by-step one to
    rounding (~1e-15 relative).  Step by step (the general path) when the
    record is shorter than two blocks, or a VAR grows by more than
    ``_VAR_BLOCK_MAX_GAIN`` over one block.

    Parameters
    ----------
    A : ndarray, shape (B, p, n, n)
        The VARs' coefficient matrices (dimensionless).
    Se : ndarray, shape (B, n, n)
        Their innovation covariances (output units squared).
    WG : ndarray, shape (N, n, n_p)
        The weighted sensitivities, the same for every VAR (per output unit
        and parameter unit).

    Returns
    -------
    ndarray, shape (n_p,)
        The meats' diagonals summed over the batch (per parameter unit squared).
    """
    B, p, n = A.shape[0], A.shape[1], A.shape[-1]
    N, _, c = WG.shape
    L = max(p, math.isqrt(N))
    nb = -(-N // L)
    pn, M = p * n, nb * c
    At = np.ascontiguousarray(np.swapaxes(A, -1, -2))                 # A_lᵀ
    # K[r]: the first block row of F^(L−r), r = 0 … L + p − 1 (F^0 = I at r ≥ L)
    K = np.zeros((L + p, B, n, pn))
    for j in range(p):
        K[L + j, :, :, j * n:(j + 1) * n] = np.eye(n)
    tk = np.empty((B, n, pn))
    for r in range(L - 1, -1, -1):
        for lag in range(p):
            np.matmul(At[:, lag], K[r + 1 + lag], out=tk)
            K[r] += tk
    if nb < 2 or not np.all(np.abs(K[:p]) <= _VAR_BLOCK_MAX_GAIN):
        return _var_meat(_var_adjoint(A, np.broadcast_to(WG, (B,) + WG.shape)), Se,
                         diagonal=True)
    # g[r]: the samples i L + r of every block i side by side, (n, (i, column)); zero
    # beyond the record, where u is zero too
    g = np.zeros((L, n, nb, c))
    blocks = g.transpose(2, 0, 1, 3)                                   # (i, r, n, column)
    full = N // L
    blocks[:full] = WG[:full * L].reshape(full, L, n, c)
    if full < nb:
        blocks[full, :N - full * L] = WG[full * L:]
    g = g.reshape(L, n, M)
    # 1. zero-carry block starts: y_j = Σ_{m < L−j} H_m g_{j+m}, H_m = K[L−m][:, :, :n],
    #    one product for all records (WG is shared)
    H = np.ascontiguousarray(K[L:0:-1, :, :, :n].transpose(1, 2, 0, 3)).reshape(B, n, L * n)
    G = g.reshape(L * n, M)
    y0 = np.empty((p, B, n, nb, c))
    for j in range(p):
        np.matmul(H[:, :, :(L - j) * n].reshape(B * n, (L - j) * n), G[j * n:],
                  out=y0[j].reshape(B * n, M))
    # 2. the true block starts s[i], the last block first (nothing after the record);
    #    one array per block, so that no product reads what it writes (numpy would copy)
    FL = np.ascontiguousarray(np.swapaxes(K[:p], 0, 1)).reshape(B, pn, pn)   # F^L
    s = np.zeros((nb + 1, B, pn, c))
    for i in range(nb - 1, -1, -1):
        si = s[i]
        np.matmul(FL, s[i + 1], out=si)
        for j in range(p):
            si[:, j * n:(j + 1) * n] += y0[j, :, :, i]
    # 3. every block from its successor's start, the meat row by row
    ring = np.empty((p + 1, B, n, nb, c))
    after = s[1:].reshape(nb, B, p, n, c)
    for j in range(p):
        ring[(L + j) % (p + 1)] = after[:, :, j].transpose(1, 2, 0, 3)
    ring = ring.reshape(p + 1, B, n, M)
    acc = np.zeros(M)
    w = np.empty((B, n, M))
    for r in range(L - 1, -1, -1):
        u = ring[r % (p + 1)]
        np.matmul(At[:, 0], ring[(r + 1) % (p + 1)], out=u)
        for lag in range(1, p):
            np.matmul(At[:, lag], ring[(r + 1 + lag) % (p + 1)], out=w)
            u += w
        u += g[r]
        np.matmul(Se, u, out=w)
        acc += np.einsum("bim,bim->m", w, u)       # uᵀ Σ_e u, summed over the records
    return acc.reshape(nb, c).sum(axis=0)


def _var_simulate(A, e):
    """``x_k = Σ_l A_l x_{k−l} + e_k`` from rest, step by step: ``A`` (p, n, n), ``e`` (B, N, n).

    The definition, which the tests hold :func:`_var_solve` to."""
    p, n = A.shape[0], A.shape[-1]
    n_boot, N = e.shape[:2]
    Acat = A.transpose(1, 0, 2).reshape(n, p * n)              # [A_1 ... A_p]
    sim = np.zeros((n_boot, N + p, n))
    for k in range(N):
        past = sim[:, k:k + p][:, ::-1].reshape(n_boot, p * n)  # lags 1..p
        sim[:, k + p] = e[:, k] + past @ Acat.T
    return sim[:, p:]


def _var_band(A, N):
    """``Φᵀ`` of a VAR over ``N`` samples in LAPACK's upper band storage, (kd + 1, n N).

    ``Φ`` is the VAR as a matrix on the stacked record ``[x_0; …; x_{N−1}]``
    (``(Φ x)_k = x_k − Σ_l A_l x_{k−l}``): unit lower triangular with ``p n
    + n − 1`` sub-diagonals, so ``Φ x = e`` is the filter from rest and
    ``Φᵀ u = g`` its adjoint.  The unit diagonal (row ``kd``) is left unset:
    the solves take it as given (``diag="U"``)."""
    p, n = A.shape[0], A.shape[-1]
    kd = (p + 1) * n - 1
    ab = np.zeros((kd + 1, n * N))
    for lag in range(1, p + 1):
        for i in range(n):
            for j in range(n):       # (Φᵀ)[r n + i, (r + lag) n + j] = −A_lag[j, i]
                ab[kd - (lag * n + j - i), lag * n + j::n] = -A[lag - 1, j, i]
    return ab


def _var_solve(A, b, *, adjoint):
    """The VAR filter from rest (``adjoint=False``: ``Φ x = b``) or its adjoint (``Φᵀ u = b``).

    ``A`` (p, n, n), ``b`` (N, n, c); returns (N, n, c).  One banded
    triangular solve (LAPACK ``dtbtrs`` through scipy.linalg.lapack) instead
    of N Python steps: the recursion in compiled code, the same sums in
    LAPACK's order (equal to :func:`_var_adjoint`/:func:`_var_simulate` to
    rounding, ~1e-15 relative)."""
    N, n, c = b.shape
    x, info = scipy.linalg.lapack.dtbtrs(_var_band(A, N), b.reshape(N * n, c), uplo="U",
                                         trans="N" if adjoint else "T", diag="U")
    if info != 0:                            # never for a unit diagonal
        raise EstimationError(f"autoregressive covariance: LAPACK dtbtrs failed (info {info})")
    return x.reshape(N, n, c)


def _var_meat(u, Se, *, diagonal=False):
    """``Σ_k u_kᵀ Σ_e u_k`` of ``u`` (N, n, n_p), or its diagonal summed over a batch.

    ``diagonal``: ``u`` (B, N, n, n_p) and ``Se`` (B, n, n), returns (n_p,);
    else (n_p, n_p)."""
    if not diagonal:
        return np.tensordot(u, np.tensordot(u, Se, axes=(1, 0)), axes=([0, 1], [0, 2]))
    B, N, n, n_p = u.shape
    # record by record: each record's transposed copy (n, N n_p) stays in cache, where
    # one of the whole batch (~8 MB for 40 records of 600 samples) did not (measured:
    # 2.9 instead of 7.3 ms; the same products, the sums over records in another order)
    acc = np.zeros(N * n_p)
    for b in range(B):
        uT = np.ascontiguousarray(np.swapaxes(u[b], 0, 1)).reshape(n, N * n_p)
        w = Se[b] @ uT                         # Σ_e u of the record, (n, N n_p)
        w *= uT
        acc += w.sum(axis=0)
    return acc.reshape(N, n_p).sum(axis=0)


def autoregressive_residual_covariance(v, dv, s, M_inv, *, max_order=None, n_boot=40, seed=0):
    """Covariance of a time-domain fit with coloured residuals from a vector autoregression.

    The estimate's first-order error is ``−M⁻¹ Gᵀ W v`` (``W = S⁻¹``), so
    its covariance is the sandwich ``M⁻¹ Gᵀ W Σ_vv W G M⁻¹``.  Here
    ``Σ_vv`` is modelled, not windowed: a vector autoregression of all
    outputs together, ``v_k = Σ_l A_l v_{k−l} + e_k`` (order by the BIC up
    to Schwert's ``12 (N/100)^¼``, least squares), run from rest over the
    record, so that ``Σ_vv = Ψ (I ⊗ Σ_e) Ψᵀ`` with ``Ψ`` its impulse
    response and the meat is ``Σ_k u_kᵀ Σ_e u_k``, ``u = Ψᵀ W G`` (one
    backward pass, every lag of the record, no taper; den Haan & Levin's
    VARHAC, without their stationarity, so a residual that integrates a
    gust is covered too).

    The fit absorbs residual power: ``Gᵀ W v̂ = 0`` at the estimate, and the
    residual's correlated power sits where the sensitivities do (a gust
    exciting the aircraft's own mode), so the autoregression of the fitted
    residuals underestimates the meat (by 30–50 % of the variance on the yaw
    rig model under 0.5 s gusts).  A parametric bootstrap measures this:
    ``n_boot`` records drawn from the fitted autoregression, projected as
    the fit projects them (``v̂* = v* − G M⁻¹ Gᵀ W v*``), and given the same
    autoregression; the meat is scaled per parameter by the ratio of the
    autoregression's meat to the bootstrap mean, ``D meat D`` (positive
    semi-definite, correlations kept).  The draws come from
    ``numpy.random.default_rng(seed)``: the same residuals give the same
    bounds.

    Parameters
    ----------
    v : ndarray, shape (n_out, N)
        Residuals at the estimate (output units).
    dv : ndarray, shape (n_out, N, n_p)
        Residual sensitivities at the estimate (output units per parameter unit).
    s : ndarray, shape (n_out,)
        Noise variances used in the fit (S_vv diagonal, output units squared).
    M_inv : ndarray, shape (n_p, n_p)
        Conventional Cramér–Rao covariance, the inverse of ``Σ Gᵀ S⁻¹ G``.
    max_order : int, optional
        Largest autoregression order tried (default Schwert's rule).
    n_boot : int
        Bootstrap records for the absorption correction; 0 for none.
    seed : int
        Seed of the bootstrap draws.

    Returns
    -------
    ndarray, shape (n_p, n_p)
        The corrected covariance (parameter units squared).

    References
    ----------
    den Haan, W. J. and Levin, A. T., "A practitioner's guide to robust
    covariance matrix estimation", in *Handbook of Statistics* 15, 1997
    (VARHAC); Schwert, G. W., J. Business & Economic Statistics 7(2), 1989
    (the order bound); Efron, B. and Tibshirani, R. J., *An Introduction
    to the Bootstrap*, 1993, ch. 10 (bootstrap bias correction).

    Examples
    --------
    White residuals give the conventional bound back:

    >>> rng = np.random.default_rng(0)
    >>> G = rng.normal(size=(1, 2000, 1))
    >>> v = rng.normal(size=(1, 2000))
    >>> M_inv = np.linalg.inv(np.einsum("onp,onq->pq", G, G))
    >>> c = autoregressive_residual_covariance(v, G, np.ones(1), M_inv)
    >>> bool(abs(np.sqrt(c[0, 0] / M_inv[0, 0]) - 1) < 0.1)
    True
    """
    v = np.asarray(v, float)
    dv = np.asarray(dv, float)
    s = np.asarray(s, float)
    n, N, n_p = dv.shape
    x = v - v.mean(axis=1, keepdims=True)
    if max_order is None:
        max_order = int(12 * (N / 100.0) ** 0.25)
    max_order = int(max(1, min(max_order, (N - 1) // (2 * n + 2))))
    p = _var_order(x, max_order)
    A, Se = _var_fit(x, p)
    WG = np.moveaxis(dv / s[:, None, None], 1, 0)                  # (N, n, n_p)
    meat = _var_meat(_var_solve(A, WG, adjoint=True), Se)
    if n_boot:
        lam, V = np.linalg.eigh(Se)
        root = V * np.sqrt(np.maximum(lam, 0.0))
        e = np.random.default_rng(seed).standard_normal((n_boot, N, n)) @ root.T
        sim = _var_solve(A, np.moveaxis(e, 0, -1), adjoint=False)   # (N, n, n_boot)
        flat = np.moveaxis(sim, 2, 0).swapaxes(1, 2).reshape(n_boot, n * N)
        G = dv.reshape(n * N, n_p)
        # v̂* = v* − G M⁻¹ Gᵀ W v*, then centred: in place, the same operations without
        # two fresh 0.8 MB arrays (their page faults cost ~0.1 ms each, issue 12)
        fitted = (flat @ WG.transpose(1, 0, 2).reshape(n * N, n_p)) @ M_inv @ G.T
        fitted = np.subtract(flat, fitted, out=fitted).reshape(n_boot, n, N)
        fitted -= fitted.mean(axis=2, keepdims=True)
        Ab, Sb = _var_fit(fitted, p)
        # only the diagonal of their meat: all the correction uses
        boot = _var_boot_meat(Ab, Sb, WG) / n_boot
        d = np.sqrt(np.divide(np.diag(meat), boot, out=np.ones(n_p), where=boot > 0))
        meat = meat * d[:, None] * d[None, :]
    meat = 0.5 * (meat + meat.T)
    return M_inv @ meat @ M_inv


# ---------------------------------------------------------------------------
# the residuals' process-noise model, by restricted maximum likelihood (issue 13)
# ---------------------------------------------------------------------------

def _gm_noise_system(A, C, dt_s, tau_s):
    """The residual model: ``x' = A x + g`` with ``g_j`` unit first-order gusts of ``tau_s``.

    Discrete, the gust held over a step as the generators of first-order
    gusts run it: ``z_{k+1} = F z_k + b e_k``, ``z = [x; g]``, ``e``
    standard normal per channel, ``b = [0; sqrt(1 − a²) I]``, ``a =
    exp(−dt/τ)``, outputs ``Cz z = C x``.  Returns ``F`` (2n, 2n), ``b``
    (2n, n), ``Cz`` (n_y, 2n)."""
    n = A.shape[0]
    Phi, G0, _ = discretise(A, np.eye(n), dt_s, "zoh")
    a = float(np.exp(-dt_s / tau_s))
    F = np.zeros((2 * n, 2 * n))
    F[:n, :n], F[:n, n:], F[n:, n:] = Phi, G0, a * np.eye(n)
    b = np.zeros((2 * n, n))
    b[n:] = np.sqrt(1.0 - a * a) * np.eye(n)
    return F, b, np.hstack([C, np.zeros((C.shape[0], n))])


def _impulse(F, b, Cz, N):
    """``h`` (n_ch, n_y, N): the outputs ``k`` steps after a unit innovation of each channel.

    ``h[..., 0] = 0`` (an innovation at step ``i`` moves the state at
    ``i + 1``), so ``T_j[k, i] = h_j[k − i]`` is the channel's lower
    triangular Toeplitz map from innovations to outputs, from rest."""
    n_ch, n2 = b.shape[1], F.shape[0]
    # z_k = F^k b_j for every channel: the models' own vectorised scan
    Z = propagate(np.broadcast_to(F, (n_ch, n2, n2)), np.zeros((n_ch, N - 2, n2)), b.T)
    h = np.zeros((n_ch, Cz.shape[0], N))
    h[:, :, 1:] = np.einsum("yz,ckz->cyk", Cz, Z)
    return h


class _Toeplitz:
    """Products with the channels' Toeplitz maps ``T_j`` by FFT (no N × N matrix).

    ``tt(X)``: ``T_jᵀ X`` for ``X`` (n_y, N, p), a correlation, (n_ch, N, p);
    ``t(Y)``: ``T_j Y_j`` for ``Y`` (n_ch, N, p), a convolution, (n_y, N, p)
    summed over the channels after weighting by ``c`` (n_ch,)."""

    def __init__(self, h):
        self.N = h.shape[-1]
        self.nfft = 1 << int(np.ceil(np.log2(2 * self.N)))
        self.Hf = np.fft.rfft(h, self.nfft, axis=-1)              # (n_ch, n_y, nf)
        self.cum = np.cumsum(h * h, axis=-1)                        # diag of T_j T_jᵀ

    def tt(self, X):
        Xf = np.fft.rfft(X, self.nfft, axis=1)                      # (n_y, nf, p)
        U = np.einsum("coF,oFp->cFp", self.Hf.conj(), Xf)
        return np.fft.irfft(U, self.nfft, axis=1)[:, :self.N]

    def t(self, Y, c):
        Yf = np.fft.rfft(Y * c[:, None, None], self.nfft, axis=1)  # (n_ch, nf, p)
        V = np.einsum("coF,cFp->oFp", self.Hf, Yf)
        return np.fft.irfft(V, self.nfft, axis=1)[:, :self.N]


def _sampled_covariances(F, b, Cz, idx):
    """``K_j`` (n_ch, n_y M, n_y M): the outputs' covariance per unit channel at the
    samples ``idx`` (M of them, increasing), output by output, from rest.

    ``Cov(y_k, y_l) = Cz F^{k−l} P_l Czᵀ`` (``k ≥ l``), ``P_l = Σ_{m<l} F^m b_j
    b_jᵀ F^{mᵀ}`` the state covariance at step ``l``; the powers and the
    state covariances come from the models' vectorised scan
    (:func:`~sidlib.models.propagate`), so any sample times cost the same."""
    idx = np.asarray(idx)
    n2, n_ch = b.shape
    n_y, M = Cz.shape[0], idx.size
    top = int(idx[-1]) + 1
    # F^m b_j for m < idx[-1]; Cz F^m for every lag up to it, as (Fᵀ)^m Czᵀ (n_y scans)
    Z = propagate(np.broadcast_to(F, (n_ch, n2, n2)), np.zeros((n_ch, max(top - 2, 0), n2)),
                  b.T)[:, :max(top - 1, 0)]                        # (n_ch, top - 1, 2n)
    CF = np.swapaxes(propagate(np.broadcast_to(F.T, (n_y, n2, n2)),
                               np.zeros((n_y, top - 1, n2)), Cz), 0, 1)   # (top, n_y, 2n)
    CZ = np.einsum("yi,cmi->cmy", Cz, Z)                            # Cz F^m b_j
    # P_l Czᵀ at the samples: running sums of z_m (Cz z_m)ᵀ, 0 at step 0
    run = np.concatenate([np.zeros((n_ch, 1, n2, n_y)),
                          np.cumsum(Z[:, :, :, None] * CZ[:, :, None, :], axis=1)], axis=1)
    PC = run[:, idx].transpose(1, 2, 0, 3).reshape(M, n2, n_ch * n_y)   # (M, 2n, n_ch n_y)
    # the lower triangle sample by sample, one product each: D[a, l] = Cz F^{k_a − k_l} P_l
    # Czᵀ for a ≥ l (a batched product of the M² small blocks costs 7 times more)
    D = np.empty((M, M, n_ch, n_y, n_y))
    for l in range(M):
        blk = (CF[idx[l:] - idx[l]].reshape(-1, n2) @ PC[l]).reshape(M - l, n_y, n_ch, n_y)
        blk = blk.transpose(0, 2, 1, 3)
        D[l:, l] = blk
        D[l, l + 1:] = np.swapaxes(blk[1:], -1, -2)
    return D.transpose(2, 3, 0, 4, 1).reshape(n_ch, n_y * M, n_y * M)


def _reml_objective(eta, K, y, X, n_ch, blocks, info=False, value_only=False):
    """−2 × the restricted log-likelihood of ``y`` (up to a constant) and its gradient in ``eta``.

    ``Σ = Σ_j e^{η_j} K_j + Σ_o e^{η_{n_ch+o}} I_o`` (``blocks``: the rows of
    each output); REML for the variance parameters with ``X`` the fixed
    effects (Harville 1977): ``log|Σ| + log|Xᵀ Σ⁻¹ X| + yᵀ P y``, ``P = Σ⁻¹
    − Σ⁻¹ X (Xᵀ Σ⁻¹ X)⁻¹ Xᵀ Σ⁻¹``; gradient ``tr(P ∂Σ) − yᵀ P ∂Σ P y``.
    ``X`` an orthonormal basis (only its span matters).  ``info``: also the
    average information ``yᵀ P ∂Σ_i P ∂Σ_j P y`` in ``eta`` (Gilmour,
    Thompson & Cullis 1995), the Gauss–Newton Hessian of the objective.
    ``value_only``: the objective alone, by triangular solves (no inverse)."""
    c = np.exp(eta)
    S = np.tensordot(c[:n_ch], K, axes=1)
    S[np.diag_indices_from(S)] += np.repeat(c[n_ch:], blocks)
    lapack = scipy.linalg.lapack
    L, err = lapack.dpotrf(S, lower=1, clean=1)   # clean: the upper triangle zeroed
    if err != 0:
        if value_only:
            return np.inf
        return (np.inf, np.zeros_like(eta)) + ((np.eye(eta.size),) if info else ())
    if value_only:             # the value alone (the line search's): solves, no inverse
        SyX, err = lapack.dpotrs(L, np.column_stack([y, X]), lower=1)
        XSX = X.T @ SyX[:, 1:]
        sign, logdet_x = np.linalg.slogdet(XSX)
        if sign <= 0 or err != 0:
            return np.inf
        Py = SyX[:, 0] - SyX[:, 1:] @ np.linalg.solve(XSX, X.T @ SyX[:, 0])
        return 2.0 * np.log(np.diag(L)).sum() + logdet_x + y @ Py
    # Σ⁻¹ in the lower triangle; LAPACK leaves the (zero) upper one alone, so the full
    # matrix is it plus its transpose with the diagonal halved (exact, and without the
    # two np.tril copies)
    Si, err = lapack.dpotri(L, lower=1)
    Si += Si.T
    Si[np.diag_indices_from(Si)] *= 0.5
    SX = Si @ X
    XSX = X.T @ SX
    sign, logdet_x = np.linalg.slogdet(XSX)
    if sign <= 0:
        return (np.inf, np.zeros_like(eta)) + ((np.eye(eta.size),) if info else ())
    Xi = np.linalg.inv(XSX)
    Py = Si @ y - SX @ (Xi @ (SX.T @ y))
    val = 2.0 * np.log(np.diag(L)).sum() + logdet_x + y @ Py
    B = SX @ np.linalg.cholesky(Xi)               # P = Σ⁻¹ − B Bᵀ
    g = np.empty_like(eta)
    for j in range(n_ch):
        KB = K[j] @ B
        g[j] = c[j] * (np.sum(Si * K[j]) - np.sum(B * KB) - Py @ K[j] @ Py)
    dP, edges = np.diag(Si) - np.sum(B * B, axis=1), np.concatenate([[0], np.cumsum(blocks)])
    for o in range(len(blocks)):
        sl = slice(edges[o], edges[o + 1])
        g[n_ch + o] = c[n_ch + o] * (dP[sl].sum() - Py[sl] @ Py[sl])
    if not info:
        return val, g
    # ∂Σ_i P y for every parameter, then P applied: AI = Uᵀ P U (in eta: times c_i c_j)
    U = np.empty((y.size, eta.size))
    for j in range(n_ch):
        U[:, j] = K[j] @ Py
    for o in range(len(blocks)):
        U[:, n_ch + o] = 0.0
        U[edges[o]:edges[o + 1], n_ch + o] = Py[edges[o]:edges[o + 1]]
    U *= c
    PU = Si @ U - B @ (B.T @ U)
    return val, g, U.T @ PU


def _reml_scoring(eta, lo, hi, args, *, max_iter=40, tol=1e-7):
    """Minimise :func:`_reml_objective` in the box ``[lo, hi]`` by Fisher scoring.

    Newton steps with the average information (Levenberg-damped, halved
    until the objective falls), the parameters at a bound that the
    gradient pushes outwards held there.  Written by hand: scipy's
    bounded quasi-Newton (L-BFGS-B) takes 15-50 evaluations per fit here,
    scoring 4-8.  Returns ``(objective, eta)``."""
    f, g, H = _reml_objective(eta, *args, info=True)
    for _ in range(max_iter if np.isfinite(f) else 0):
        held = ((eta <= lo) & (g > 0)) | ((eta >= hi) & (g < 0))
        free = ~held
        if not free.any():
            break
        Hf = H[np.ix_(free, free)]
        lam = 1e-9 * np.trace(Hf) / Hf.shape[0]
        step = np.zeros_like(eta)
        step[free] = -np.linalg.solve(Hf + lam * np.eye(Hf.shape[0]), g[free])
        for _ in range(12):
            trial = np.clip(eta + step, lo, hi)
            ft = _reml_objective(trial, *args, value_only=True)
            if ft <= f:
                break
            step *= 0.5
        else:
            break
        done = f - ft <= tol * (1.0 + abs(f))
        eta, f = trial, ft
        if done:
            break
        f, g, H = _reml_objective(eta, *args, info=True)
    return f, eta


def _measurement_spectrum(v, WG, c, r, F, b, Cz, nfft, *, smooth=8, min_bins=20):
    """``S_m`` (n_y, nfft // 2 + 1): the measurement noise's spectrum per output on the
    ``nfft``-point FFT grid (variance per unit of normalised frequency: white noise
    of variance ``σ²`` is ``σ²`` everywhere), and its in-band white level ``r_in`` (n_y,).

    The REML's white noise ``r`` is the measurement noise's whole variance;
    where that is not white (a structural vibration, sensor dynamics), ``r``
    spread over every frequency overstates it in the sensitivities' band,
    and so the bound.  So the spectrum is taken from the data where the fit
    cannot have absorbed anything, above the band (``1.5 f95``, ``f95``
    where 95 % of the widest parameter's weighted sensitivity energy lies):
    the residuals' periodogram (Hann-tapered, so that a neutral mode's drift
    does not leak into it; smoothed over ``2 smooth + 1`` bins of the
    record's own grid) less the gust model's stationary spectrum
    (``F, b, Cz`` from :func:`_gm_noise_system`, channel variances ``c``).
    In the band it is white, at the
    median of that difference over the lower half of the frequencies above
    the band (robust to narrow peaks; capped at ``r``); above, the larger of
    that level and the difference.  With fewer than ``min_bins`` bins of the
    record's grid above the band it is ``r``, white."""
    n_y, N = v.shape
    E = (np.abs(np.fft.rfft(WG, axis=1)) ** 2).sum(axis=0)          # (N//2 + 1, n_p)
    cum = np.cumsum(E, axis=0) / np.maximum(E.sum(axis=0), 1e-300)
    fN = np.fft.rfftfreq(N)                                          # cycles per sample
    fc = 1.5 * float(max(fN[int(np.argmax(cum[:, j] >= 0.95))] for j in range(E.shape[1])))
    f = np.fft.rfftfreq(nfft)
    if np.count_nonzero(fN > fc) < 2 * min_bins:
        return np.repeat(r[:, None], f.size, axis=1), r
    above = f > fc
    taper = np.hanning(N)
    taper /= np.sqrt(np.mean(taper * taper))
    Pv = np.abs(np.fft.rfft(v * taper, nfft, axis=1)) ** 2 / N
    width = 2 * (smooth * nfft // N) + 1           # odd: the smoothed spectrum keeps its size
    kernel = np.ones(width) / width
    Ps = np.array([np.convolve(np.pad(p_, width // 2, mode="reflect"), kernel, "valid")
                   for p_ in Pv])
    # the gust's stationary spectrum above the band, |Cz (e^{jω} − F)⁻¹ b_j|² per channel
    n2 = F.shape[0]
    z = np.exp(2j * np.pi * f[above])
    H = Cz @ np.linalg.solve(z[:, None, None] * np.eye(n2) - F,
                             np.broadcast_to(b, (z.size,) + b.shape))    # (f, n_y, n_ch)
    excess = np.zeros_like(Ps)
    excess[:, above] = Ps[:, above] - np.einsum("c,foc->of", c, np.abs(H) ** 2)
    near = above & (f <= 0.5 * (fc + 0.5))
    r_in = np.clip(np.median(excess[:, near], axis=1), 1e-12 * r, r)
    S = np.where(above, np.maximum(excess, r_in[:, None]), r_in[:, None])
    return S, r_in


def _absorbed_weights(G, w, c, Sm, top, iters=2):
    """The weights ``1/E[ŝ_o]`` at the noise model, and the sandwich's parts there.

    ``E[ŝ_o]``, the mean square of output ``o``'s fitted residual under the
    model, is ``(1/N) Σ_k [(I − H) Σ (I − H)ᵀ]_kk`` with ``H = G M⁻¹ Gᵀ W``
    the fit's projection: less than the model's own variance by what the
    fit absorbs.  ``Σ`` is the gust's part (``c``, ``top``) and the measurement
    noise's, stationary per output with the spectrum ``Sm`` (n_y, nfft // 2 + 1)
    on ``top``'s grid (a Toeplitz covariance: its products by a circulant
    embedding, ``nfft ≥ 2N``).  Iterated from the fit's weights ``w``.
    Returns ``(M⁻¹, meat, E[ŝ])`` at the final weights: ``meat = Gᵀ W Σ W G``."""
    N, nfft = top.N, top.nfft
    r0 = np.fft.irfft(Sm, nfft, axis=1)[:, 0]                         # its variances
    for it in range(iters + 1):
        WG = G * w[:, None, None]
        Mb = np.linalg.inv(np.einsum("onp,onq->pq", G, WG))
        U = top.tt(WG)                                               # (n_ch, N, p)
        RWG = np.fft.irfft(np.fft.rfft(WG, nfft, axis=1) * Sm[:, :, None], nfft,
                           axis=1)[:, :N]                            # Σ_m W G
        meat = (np.einsum("cnp,cnq,c->pq", U, U, c)
                + np.einsum("onp,onq->pq", WG, RWG))
        if it == iters:
            return Mb, 0.5 * (meat + meat.T), 1.0 / w
        SWG = top.t(U, c) + RWG                                      # Σ W G, (n_y, N, p)
        GM = G @ Mb
        diag = np.einsum("c,con->on", c, top.cum) + r0[:, None]
        e = diag - 2.0 * np.sum(GM * SWG, axis=-1) + np.sum((GM @ meat) * GM, axis=-1)
        w = 1.0 / np.maximum(e.mean(axis=1), 1e-300)


def process_noise_residual_covariance(v, dv, s, M_inv, A, C, dt_s, *, tau_s=None,
                                      samples=None, full_output=False):
    """Covariance of a time-domain fit whose residuals are the model's response to a gust.

    Output error leaves the process noise (turbulence) in the residuals:
    at the truth they are the model's own response to it plus the
    measurement noise.  Here that is their model: a first-order
    Gauss–Markov gust of correlation time ``τ`` into every state equation
    (``x' = A x + g``, ``A``, ``C`` the fitted model's matrices; each
    channel its own intensity) and white noise per output.  The intensities,
    the measurement-noise variances and ``τ`` are estimated from the fitted
    residuals by restricted maximum likelihood (REML, Patterson & Thompson
    1971; Harville 1977), which takes as data only the residuals' part
    orthogonal to the sensitivities: the fit absorbs the residual power
    where the sensitivities are (``Gᵀ W v̂ = 0``), which biases any
    estimate of ``Σ_vv`` from the residuals as they stand (the
    autoregression, Morelli–Klein), most of all on a neutral mode (roll: the
    angle integrates the gust and the fit takes the drift for a parameter
    change).  REML on ``samples`` samples per output (a dense likelihood; the
    low-frequency noise it is about is sampled finely enough), one in each
    step of ``N/samples`` at a random place in it (a fixed seed): content
    faster than the gust model, a structural vibration, is then uncorrelated
    between the samples and is taken for white measurement noise, where a
    regular grid would alias it into a slow, gust-like wave.  Maximised by
    Fisher scoring with the average information
    for each ``τ`` of a scan of the profile likelihood in ``log τ``, refined
    by a parabola.  The gust is kept only if it explains the
    residuals significantly better than white noise (a likelihood-ratio
    test at 5 % against the χ² of its ``n + 1`` parameters); else the
    residuals are taken as white and ``M_inv`` is returned.

    The sandwich is then evaluated at the weights the fit has on average,
    ``W = diag(1/E[ŝ_o])`` with ``E[ŝ_o]`` the expected mean square of the
    fitted residuals under the model: the fit's own weights come from a
    few low-frequency cycles and scatter by two orders of magnitude from
    record to record on roll, and the sandwich at them is not the scatter
    of the estimator (which averages over them).  The measurement noise
    there is stationary with the spectrum :func:`_measurement_spectrum`
    finds: white in the sensitivities' band at the level the residuals show
    just above it, and the residuals' own spectrum (less the gust's) above
    (the REML's white variance spread over every frequency would carry a
    vibration's power into the band).  All products with the ``N × N``
    covariances are FFT convolutions (``O(N log N)``).

    It trusts its residual model: slow content a gust through the model
    cannot produce (an attitude filter's error) is taken for a gust, and
    the bound can turn pessimistic (up to 1.8 of the scatter on the quiet
    rig's yaw records); see :mod:`sidlib.estimation.time_domain`.

    Parameters
    ----------
    v : ndarray, shape (n_out, N)
        Residuals at the estimate (output units).
    dv : ndarray, shape (n_out, N, n_p)
        Residual sensitivities at the estimate (output units per parameter unit).
    s : ndarray, shape (n_out,)
        Noise variances used in the fit (output units squared).
    M_inv : ndarray, shape (n_p, n_p)
        Conventional Cramér–Rao covariance (returned for white residuals).
    A : ndarray, shape (n, n), 1/s
        State matrix of the fitted model.
    C : ndarray, shape (n_out, n)
        Its output matrix (output units per state unit).
    dt_s : float, s
        Sample interval.
    tau_s : float, s, optional
        The gust's correlation time if known; estimated if omitted.
    samples : int, optional
        Samples per output in the REML likelihood (default ``max(40, 200 //
        n_out)``: a likelihood of about 200 samples in all).
    full_output : bool
        Also return the noise model: a dict with ``tau_s``, ``gust_var``
        (n,) (state units/s squared), ``noise_var`` (n_out,), its in-band
        white level ``inband_noise_var`` (n_out,), the
        expected residual variances ``residual_var`` (n_out,), ``gust``
        (whether the gust was kept) and ``likelihood_ratio``.

    Returns
    -------
    ndarray, shape (n_p, n_p)
        The corrected covariance (parameter units squared).

    References
    ----------
    Patterson, H. D. and Thompson, R., Biometrika 58(3), 1971; Harville,
    D. A., J. American Statistical Association 72(358), 1977 (REML);
    Gilmour, A. R., Thompson, R. and Cullis, B. R., Biometrics 51(4), 1995
    (average information);
    Maine, R. E. and Iliff, K. W., NASA RP-1168, 1986, ch. 7 (process
    noise in output error).

    Examples
    --------
    In white residuals it finds no gust, and the bound is the conventional one:

    >>> rng = np.random.default_rng(1)
    >>> dv, v = rng.normal(size=(1, 600, 1)), rng.normal(size=(1, 600))
    >>> M_inv = np.array([[1 / np.sum(dv * dv)]])
    >>> cov, info = process_noise_residual_covariance(v, dv, np.ones(1), M_inv, [[-1.0]],
    ...                                               [[1.0]], 0.01, full_output=True)
    >>> info["gust"], bool(np.all(cov == M_inv))
    (False, True)
    """
    # a few hundred 200 x 200 factorisations: threaded BLAS on a busy machine made them
    # 25 times slower (measured, 2 cores), so one thread for them
    with one_blas_thread():
        return _process_noise_covariance(v, dv, s, M_inv, A, C, dt_s, tau_s=tau_s,
                                         samples=samples, full_output=full_output)


def _process_noise_covariance(v, dv, s, M_inv, A, C, dt_s, *, tau_s, samples, full_output):
    """The body of :func:`process_noise_residual_covariance`."""
    v = np.asarray(v, float)
    dv = np.asarray(dv, float)
    s = np.asarray(s, float)
    A = np.atleast_2d(np.asarray(A, float))
    C = np.atleast_2d(np.asarray(C, float))
    n_y, N, n_p = dv.shape
    n = A.shape[0]
    if samples is None:
        samples = max(40, 200 // n_y)
    step = max(1, int(np.ceil(N / samples)))
    # every step-th sample, each moved by a random fraction of a step (fixed seed):
    # content faster than the gust model (a structural vibration) is then uncorrelated
    # between the samples and is taken as white measurement noise, where point
    # samples on a regular grid alias it into a slow, gust-like wave
    idx = np.arange(0, N, step)
    idx = np.minimum(idx + np.random.default_rng(0).integers(0, step, idx.size), N - 1)
    M = idx.size
    blocks = np.full(n_y, M)
    y = v[:, idx].ravel()
    X = np.concatenate([dv[:, idx].reshape(n_y * M, n_p),
                        np.kron(np.eye(n_y), np.ones((M, 1)))], axis=1)   # and the means
    # an orthonormal basis of the fixed effects' span: a bias parameter duplicates a mean
    # column, and REML depends on the span only
    Ux, sx, _ = np.linalg.svd(X, full_matrices=False)
    X = Ux[:, sx > 1e-10 * sx[0]]
    r0 = np.clip(0.5 * np.mean(np.diff(v, axis=1) ** 2, axis=1), 1e-6 * s, s)
    T = N * dt_s

    covariances = {}           # by τ: the white-noise fit reuses the chosen τ's

    def fit(tau, eta0, white=False):
        F, b, Cz = _gm_noise_system(A, C, dt_s, tau)
        if tau not in covariances:
            covariances[tau] = _sampled_covariances(F, b, Cz, idx)
        K = covariances[tau]
        scale = np.array([np.trace(k) / k.shape[0] for k in K])
        keep = scale > 0
        K = K / np.where(keep, scale, 1.0)[:, None, None]
        ref = float(np.mean(s))
        lo = np.concatenate([np.full(n, np.log(1e-8 * ref)), np.log(1e-8 * s)])
        hi = np.concatenate([np.where(keep & (not white), np.log(1e2 * ref), lo[:n]),
                             np.log(1e2 * s)])
        f, eta = _reml_scoring(np.clip(eta0, lo, hi), lo, hi, (K, y, X, n, blocks))
        return f, eta, np.where(keep, scale, 1.0), (F, b, Cz)

    eta0 = np.concatenate([np.log(np.full(n, max(np.mean(s - r0), 1e-3 * np.mean(s)) / n)),
                           np.log(r0)])
    if tau_s is not None:
        best = (tau_s,) + fit(tau_s, eta0)
    else:
        # the profile likelihood in log τ: a scan, then the vertex of the parabola through
        # the best point and its neighbours
        grid = np.log(np.geomspace(max(2 * dt_s, 0.5 * step * dt_s), T / 3, 5))
        runs = []
        for lt in grid:
            runs.append((float(np.exp(lt)),) + fit(float(np.exp(lt)),
                                                   eta0 if not runs else runs[-1][2]))
        f = np.array([r_[1] for r_ in runs])
        i = int(np.argmin(f))
        if 0 < i < grid.size - 1 and np.all(np.isfinite(f[i - 1:i + 2])):
            x, yv = grid[i - 1:i + 2], f[i - 1:i + 2]
            den = (x[0] - x[1]) * (x[0] - x[2]) * (x[1] - x[2])
            a2 = (x[2] * (yv[1] - yv[0]) + x[1] * (yv[0] - yv[2]) + x[0] * (yv[2] - yv[1])) / den
            a1 = (x[2] ** 2 * (yv[0] - yv[1]) + x[1] ** 2 * (yv[2] - yv[0])
                  + x[0] ** 2 * (yv[1] - yv[2])) / den
            if a2 > 0:
                lt = float(np.clip(-a1 / (2 * a2), x[0], x[2]))
                runs.append((float(np.exp(lt)),) + fit(float(np.exp(lt)), runs[i][2]))
        best = min(runs, key=lambda r_: r_[1])
    tau, f_gust, eta, scale, (F, b, Cz) = best
    c = np.exp(eta[:n]) / scale                 # per unit-variance channel
    r = np.exp(eta[n:])
    # white residuals: the gust model must explain significantly more than white noise
    # alone (likelihood ratio against the χ² of its n + 1 extra parameters at 5 %),
    # or a gust fitted to chance would widen the bounds of a quiet record
    f_white = fit(tau, eta0, white=True)[0]
    lr = float(f_white - f_gust)
    gust = lr > 2.0 * scipy.special.gammaincinv(0.5 * (n + 1), 0.95)
    if not gust:           # white residuals: the conventional bound, from every sample
        return (M_inv, {"tau_s": float(tau), "gust_var": np.zeros(n), "noise_var": s,
                        "inband_noise_var": s, "residual_var": s, "gust": False,
                        "likelihood_ratio": lr}
                ) if full_output else M_inv
    top = _Toeplitz(_impulse(F, b, Cz, N))
    Sm, r_in = _measurement_spectrum(v, dv / s[:, None, None], c, r, F, b, Cz, top.nfft)
    Mb, meat, s_bar = _absorbed_weights(dv, 1.0 / s, c, Sm, top)
    cov = Mb @ meat @ Mb
    if not full_output:
        return cov
    return cov, {"tau_s": float(tau), "gust_var": c, "noise_var": r, "inband_noise_var": r_in,
                 "residual_var": s_bar, "gust": bool(gust), "likelihood_ratio": lr}


def larger_covariance(cov, other):
    """``cov`` with each parameter's standard error raised to ``other``'s where that is larger.

    ``D cov D``, ``D = diag(max(1, sqrt(other_ii / cov_ii)))``: the larger of
    two bounds parameter by parameter, with ``cov``'s correlations (positive
    semi-definite as ``cov`` is).  For two models of the residuals each
    honest where its assumptions hold (:func:`process_noise_residual_covariance`
    under a gust through the model, :func:`autoregressive_residual_covariance`
    under coloured sensor errors) when the record does not say which.

    Parameters
    ----------
    cov, other : ndarray, shape (n_p, n_p)
        Covariances of the same parameters (parameter units squared).

    Returns
    -------
    ndarray, shape (n_p, n_p)

    Examples
    --------
    >>> larger_covariance(np.array([[4.0, 1.0], [1.0, 1.0]]), np.diag([1.0, 9.0]))
    array([[4., 3.],
           [3., 9.]])
    """
    cov, other = np.asarray(cov, float), np.asarray(other, float)
    a, b = np.diag(cov), np.diag(other)
    d = np.sqrt(np.divide(b, a, out=np.ones_like(a), where=a > 0))
    d = np.where(a > 0, np.maximum(d, 1.0), 1.0)
    return cov * d[:, None] * d[None, :]


def trim_offset_covariance(v, dv, s, M_inv, trim):
    """Covariance the error of a subtracted trim mean adds to a time-domain estimate.

    A record detrended by its trim (the mean of ``trim``'s samples, before
    the input starts) carries that mean's noise ``n̄_T`` as the same offset
    on every sample of each output.  The fit takes part of it for a
    parameter change: with ``a_k = M⁻¹ G_kᵀ S⁻¹`` the estimate's error is
    ``Σ_k a_k (n_k − n̄_T)``, which adds to the sandwich ``Σ a_k Σ_kl a_lᵀ``

        ``K Σ_T Kᵀ − D Kᵀ − K Dᵀ``,  ``K = Σ_k a_k``,  ``D = Σ_k a_k Cov(n_k, n̄_T)``.

    The first term is the offset, the same on every sample, which no
    stationary model of the residuals' colour holds; the second and third
    take back the part of it that a slowly varying error shares with the
    record (an attitude filter's error: the record is measured against the
    trim, and a corrected bound that models the residuals' colour has that
    part already).  Both are measured on the residuals: ``Σ_T``, the
    covariance of the means of ``L`` consecutive samples,
    ``(1/L) Σ_{|j|<L} (1 − |j|/L) Γ(j)`` with the biased sample
    cross-covariances ``Γ`` (the mean outer product of the zero-padded
    moving sums of length ``L``, positive semi-definite), and
    ``Cov(n_k, n̄_T)`` from ``Γ`` under a Bartlett window as long as the
    residuals' memory (the lag of :func:`colored_residual_covariance`'s
    ``max_lag="auto"``).  Hand-written: no library has it.

    Small where the inputs separate the parameters well; where they do not
    (two surfaces moved together, correlation 0.95) the trim's error was
    about half the variance of the control derivatives, and bounds without
    it 0.61-0.74 of the scatter (see :mod:`sidlib.estimation.time_domain`).

    Parameters
    ----------
    v : ndarray, shape (n_out, N)
        Residuals at the estimate (output units).
    dv : ndarray, shape (n_out, N, n_p)
        Residual sensitivities at the estimate.
    s : ndarray, shape (n_out,)
        Noise variances used in the fit (output units squared).
    M_inv : ndarray, shape (n_p, n_p)
        Conventional Cramér–Rao covariance, the inverse of Σ Gᵀ S⁻¹ G.
    trim : ndarray of bool, shape (N,)
        The samples whose mean was subtracted from the outputs.

    Returns
    -------
    ndarray, shape (n_p, n_p)
        The covariance to add (parameter units squared); symmetric, and
        negative in part where a slow error's share outweighs the offset.
    """
    v = np.asarray(v, float)
    m = np.asarray(trim, bool).astype(float)
    L = int(m.sum())
    n_out, N = v.shape
    if L == 0:
        return np.zeros(M_inv.shape)
    x = v - v.mean(axis=1, keepdims=True)
    c = np.concatenate([np.zeros((n_out, 1)), np.cumsum(x, axis=1)], axis=1)
    # moving sums of L samples over the record padded by L - 1 zeros on each side
    cp = np.concatenate([np.zeros((n_out, L - 1)), c, np.repeat(c[:, -1:], L - 1, axis=1)],
                        axis=1)
    S = cp[:, L:] - cp[:, :-L]                                  # (n_out, N + L - 1)
    cov_t = (S @ S.T) / (N * L * L)                             # Σ_T, the L-means' covariance
    a = np.asarray(dv, float) / np.asarray(s, float)[:, None, None]      # S⁻¹ G, (n_out, N, p)
    K = M_inv @ a.sum(axis=1).T                                 # (p, n_out)
    # Cov(n_i(k), n̄_T,j) = (1/L) Σ_l m_l Γ_ij(l − k), Γ windowed by the residuals' memory
    W = _auto_lag(v)
    nfft = 1 << int(3 * N).bit_length()
    X = np.fft.rfft(x, nfft)
    lags = np.arange(-(N - 1), N)
    taper = np.clip(1.0 - np.abs(lags) / (W + 1.0), 0.0, None)
    Mf = np.fft.rfft(m, nfft)
    D = np.zeros(K.shape)
    for i in range(n_out):
        for j in range(n_out):
            r = np.fft.irfft(np.conj(X[i]) * X[j], nfft)        # Σ_k x_i(k) x_j(k + l) at l
            g = np.concatenate([r[nfft - (N - 1):], r[:N]]) * taper / N      # lags -(N-1)..N-1
            # Σ_l m_l g(l − k) = (m * g reversed)(N − 1 + k)
            cij = np.fft.irfft(Mf * np.fft.rfft(g[::-1], nfft), nfft)[N - 1:2 * N - 1] / L
            D[:, j] += M_inv @ (a[i].T @ cij)
    out = K @ cov_t @ K.T - D @ K.T - K @ D.T
    return 0.5 * (out + out.T)


def kernel_residual_covariance(dv, s, M_inv, kernel, *, complementary=None, power=None):
    """Covariance of a frequency-domain fit whose residuals are correlated over frequency.

    The fit minimises ``Σ_o Σ_k |v_ok|² / s_o`` (Eq. 17 with one S_vv per
    output), so to first order ``θ̂ − θ = −A⁻¹ Re Σ_o G_o^H v_o / s_o`` with
    ``A = Re Σ_o G_o^H G_o / s_o``.  With residual covariance ``E[v_o
    v_o^H] = C_o`` and ``E[v_o v_oᵀ] = C̄_o`` (outputs independent) the
    estimates have the covariance (a sandwich)

        A⁻¹ [½ Re Σ_o (G_o^H C_o G_o + G_o^H C̄_o conj(G_o)) / s_o²] A⁻¹

    with ``C_o = D_o K D_o`` and ``C̄_o = D_o L D_o``: ``K``, ``L`` the
    covariance and complementary covariance of transformed unit white noise
    on the grid (:func:`sidlib.estimation.common.noise_kernel`) and ``D_o``
    diagonal, ``sqrt(s_o)`` for white residuals of power ``s_o`` (exact),
    ``sqrt(P_ok / K_kk)`` for a residual power ``P_ok`` that varies over
    the band (coloured residuals, the spectrum locally flat over the width
    of the kernel).  With ``K = I``, ``L = 0`` and white residuals this is
    ``M_inv`` itself.

    Residuals correlated *between* outputs (one gust drives every output)
    are given as a cross-spectral matrix ``P_k`` (n_out, n_out) per
    frequency: with a square root ``P_k = Q_k Q_k^H`` the residual
    covariance is ``C_(ok),(pl) = Σ_j Q_ojk K_kl conj(Q_pjl) / sqrt(K_kk
    K_ll)`` (positive semi-definite, ``K_kk P_k`` on the diagonal), and the
    sandwich has the same form with ``D_o S⁻¹ G_o`` replaced by ``Σ_o
    conj(Q_ojk) G_ok / s_o / sqrt(K_kk)`` for each column ``j``.

    Parameters
    ----------
    dv : complex ndarray, shape (n_out, F, n_p)
        Residual sensitivities at the estimate.
    s : ndarray, shape (n_out,)
        The S_vv used in the fit (mean |v|² per output).
    M_inv : ndarray, shape (n_p, n_p)
        Independent-frequency Cramér–Rao covariance ``(2 Re Σ G^H S⁻¹ G)⁻¹``
        (the bread, ``A⁻¹ = 2 M_inv``).
    kernel : complex ndarray, shape (F, F)
        Hermitian covariance of transformed white noise, mean diagonal 1.
    complementary : complex ndarray, shape (F, F), optional
        Its complementary (non-conjugate) covariance; omitted, zero.
    power : ndarray, shape (n_out, F) or complex (n_out, n_out, F), optional
        Residual power per output and frequency (smoothed |v|²), or the
        Hermitian residual cross-spectral matrix per frequency (smoothed
        ``v_o conj(v_p)``); omitted, the residuals are taken as white with
        power ``s``.

    Returns
    -------
    ndarray, shape (n_p, n_p)

    References
    ----------
    Pintelon, R. and Schoukens, J., *System Identification: A Frequency
    Domain Approach*, 2nd ed., Wiley/IEEE, 2012, secs. 2.2 (leakage and the
    covariance of DFT noise) and 9.17 (covariance of the estimates).
    """
    dv = np.asarray(dv)
    s = np.asarray(s, float)
    kdiag = np.real(np.diag(kernel))
    if power is not None and np.ndim(power) == 3:
        # square root Q_k of each P_k by eigen-decomposition (P_k may be singular,
        # so not Cholesky): Q = V sqrt(max(λ, 0))
        lam, V = np.linalg.eigh(np.moveaxis(np.asarray(power, complex), -1, 0))   # (F, r), (F, r, r)
        Q = V * np.sqrt(np.maximum(lam, 0.0) / kdiag[:, None])[:, None, :]        # (F, o, j)
        H = np.einsum("foj,ofp->jfp", Q.conj(), dv / s[:, None, None])            # (j, F, n_p)
    else:
        if power is None:
            d = np.sqrt(s)[:, None] * np.ones(dv.shape[1])
        else:
            d = np.sqrt(np.maximum(np.asarray(power, float), 0.0) / kdiag[None, :])
        H = dv * (d / s[:, None])[:, :, None]              # D_o S⁻¹ G_o, (n_out, F, n_p)
    # F² n_p work, no N·F arrays; the kernel product as a broadcast matmul
    # (BLAS, an order of magnitude faster than the same einsum)
    n_p = H.shape[-1]
    Hh = H.conj().reshape(-1, n_p).T                       # Σ_o,f as one BLAS product
    mid = np.real(Hh @ (kernel @ H).reshape(-1, n_p))
    if complementary is not None:
        mid = mid + np.real(Hh @ (complementary @ H.conj()).reshape(-1, n_p))
    mid = 0.5 * (mid + mid.T)
    return 2.0 * M_inv @ mid @ M_inv


def block_residual_covariance(v, dv, s, M_inv, *, block):
    """Covariance of a frequency-domain fit from residuals grouped in frequency blocks.

    A cluster-robust sandwich with the jackknife correction (CR3, Bell &
    McCaffrey 2002; the delete-one-block jackknife to first order): the band
    is cut into contiguous blocks of ``block`` frequencies, all outputs
    together, and with ``x_b`` the real and imaginary parts of a block's
    residuals, ``g_b`` those of its sensitivities and ``W_b`` the weights
    ``1/s_o``,

        cov = A⁻¹ [Σ_b g_bᵀ W_b ũ_b ũ_bᵀ W_b g_b] A⁻¹,
        ũ_b = (I − H_bb)⁻¹ x_b,   H_bb = g_b A⁻¹ g_bᵀ W_b,

    ``A = Re Σ G^H S⁻¹ G`` (``A⁻¹ = 2 M_inv``).  Within a block the residual
    covariance is taken as it comes (any spectrum, any correlation between
    outputs and between neighbouring frequencies); between blocks it is
    neglected, which needs blocks of at least about two natural resolutions
    1/T.  The factor ``(I − H_bb)⁻¹`` gives back the power the fit absorbed
    from the block: under turbulence the fitted residuals at a resonance
    hold only 40–60 % of the disturbance's power there, because the
    parameters the resonance identifies have moved to follow it, and a
    sandwich built from those residuals (however smoothed) is optimistic by
    as much.

    Parameters
    ----------
    v : complex ndarray, shape (n_out, F)
        Residuals on the band at the estimate.
    dv : complex ndarray, shape (n_out, F, n_p)
        Residual sensitivities at the estimate.
    s : ndarray, shape (n_out,)
        The S_vv used in the fit.
    M_inv : ndarray, shape (n_p, n_p)
        Independent-frequency bound ``(2 Re Σ G^H S⁻¹ G)⁻¹``.
    block : int
        Frequencies per block (the last blocks may be one shorter).

    Returns
    -------
    ndarray, shape (n_p, n_p)

    Notes
    -----
    Monte Carlo evidence (rig pitch, yaw and roll models, first-order
    gusts, 100 seeds, 12 s records, blocks of 9 frequencies on the 0.02 Hz
    grid): corrected s.e. / scatter 0.88–1.25, against 0.64–1.05 for the
    smoothed cross-spectrum of :func:`spectral_residual_covariance`; blocks
    of 5 are optimistic (0.74–1.0), of 17 pessimistic (up to 1.4).  See
    :mod:`sidlib.estimation.output_error`.

    References
    ----------
    Bell, R. M. and McCaffrey, D. F., "Bias reduction in standard errors for
    linear regression with multi-stage samples", Survey Methodology 28(2),
    2002; MacKinnon, J. G., Nielsen, M. Ø. and Webb, M. D., "Cluster-robust
    inference: a guide to empirical practice", J. Econometrics 232, 2023.
    """
    v = np.asarray(v)
    dv = np.asarray(dv)
    n_out, F, n_p = dv.shape
    w = 1.0 / np.asarray(s, float)
    A_inv = 2.0 * np.asarray(M_inv, float)
    n_blocks = max(1, int(np.ceil(F / max(int(block), 1))))
    # np.array_split's blocks: the first F % n_blocks one longer; each run of
    # equal blocks is solved as one batch (one LAPACK call instead of one per block)
    q, extra = divmod(F, n_blocks)
    scores = []
    for start, size, count in ((0, q + 1, extra), (extra * (q + 1), q, n_blocks - extra)):
        if count == 0 or size == 0:
            continue
        stop = start + size * count
        gb = dv[:, start:stop, :].reshape(n_out, count, size, n_p).transpose(1, 0, 2, 3)
        gb = gb.reshape(count, n_out * size, n_p)
        xb = v[:, start:stop].reshape(n_out, count, size).transpose(1, 0, 2)
        xb = xb.reshape(count, n_out * size)
        wb = np.tile(np.repeat(w, size), 2)
        g = np.concatenate([gb.real, gb.imag], axis=1)   # real-linear form of the fit
        x = np.concatenate([xb.real, xb.imag], axis=1)
        gwT = np.swapaxes(g * wb[:, None], 1, 2)         # (count, n_p, rows)
        sc = _block_scores(g, gwT, x, A_inv)
        if sc is None:                                   # the general path: I - H_bb itself
            Hbb = g @ A_inv @ gwT
            u = np.linalg.solve(np.eye(x.shape[1]) - Hbb, x[..., None])
            sc = (gwT @ u)[..., 0]
        scores.append(sc)
    score = np.concatenate(scores) if scores else np.zeros((0, n_p))
    meat = score.T @ score
    cov = A_inv @ meat @ A_inv
    return 0.5 * (cov + cov.T)


#: :func:`_block_scores` declines (the general path of
#: :func:`block_residual_covariance` decides) when some block's ``I − G_b A⁻¹``
#: has a singular value below about this: a block that alone nearly determines
#: a parameter combination (leverage near one).
_BLOCK_MIN_RCOND = 1e-8


def _block_scores(g, gwT, x, A_inv):
    """The blocks' jackknife scores ``g_bᵀ W_b (I − H_bb)⁻¹ x_b`` in parameter space, or None.

    ``H_bb = g_b A⁻¹ g_bᵀ W_b`` has rank ``n_p``, so by the push-through
    identity ``g_bᵀ W_b (I − g_b A⁻¹ g_bᵀ W_b)⁻¹ = (I − G_b A⁻¹)⁻¹ g_bᵀ W_b``
    with ``G_b = g_bᵀ W_b g_b``: one ``n_p × n_p`` solve per block instead of
    one of the block's ``2 n_out size`` rows (5 against 36 for the rig's
    pitch record; one batched inverse), the same scores to rounding
    (tests/test_fast_paths.py).
    Written by hand: an algebraic identity, not a library routine.

    Parameters
    ----------
    g : ndarray (count, rows, n_p)
        The blocks' sensitivities, real-linear form.
    gwT : ndarray (count, n_p, rows)
        ``(W_b g_b)ᵀ``.
    x : ndarray (count, rows)
        The blocks' residuals, real-linear form.
    A_inv : ndarray (n_p, n_p)
        ``A⁻¹`` (twice the independent-frequency bound).

    Returns
    -------
    ndarray (count, n_p) or None
        None when some ``I − G_b A⁻¹`` is singular or nearly so (``‖M⁻¹‖_F``
        above 1/:data:`_BLOCK_MIN_RCOND`; its scale is that of I): the
        general path decides.
    """
    n_p = g.shape[-1]
    Mb = np.eye(n_p) - (gwT @ g) @ A_inv                   # (count, n_p, n_p)
    a = (gwT @ x[..., None])[..., 0]                       # (count, n_p)
    try:
        Mi = np.linalg.inv(Mb)
    except np.linalg.LinAlgError:
        return None
    # the eigenvalues of G_b A⁻¹ are the block's leverages, in [0, 1): M's scale
    # is that of I, and ‖M⁻¹‖_F bounds 1/σ_min from above
    if not np.all(np.sum(Mi * Mi, axis=(1, 2)) * _BLOCK_MIN_RCOND ** 2 < 1.0):
        return None
    return (Mi @ a[..., None])[..., 0]


def spectral_residual_covariance(v, dv, s, M_inv, *, info_scale=1.0, window=None,
                                 kernel=None, complementary=None, cross=True, leverage=True):
    """Frequency-domain covariance corrected for a residual spectrum that is not flat.

    The frequency-domain fits weight every frequency of an output by one
    S_vv (Eq. 21).  When the residual power varies over the band (slow
    attitude-filter errors, turbulence, unmodelled dynamics) the
    Cramér–Rao bound ``M⁻¹`` is then optimistic.  This is the
    frequency-domain counterpart of the coloured-residual correction: the
    sandwich ``M⁻¹ [2 κ Re Σ_k G_k^H S⁻¹ Ŝ_k S⁻¹ G_k] M⁻¹`` with ``Ŝ_k`` the
    residual power smoothed over ``window`` neighbouring frequencies.

    Parameters
    ----------
    v : complex ndarray, shape (n_out, F)
        Residuals on the band.
    dv : complex ndarray, shape (n_out, F, n_p)
        Residual sensitivities.
    s : ndarray, shape (n_out,)
        The S_vv used in the fit.
    M_inv : ndarray, shape (n_p, n_p)
        Conventional covariance.
    info_scale : float
        Fraction κ of independent frequencies (see ``fdoe``).
    window : int, optional
        Smoothing window in frequencies (default ``2/κ + 1``, two natural
        resolutions 1/T).
    kernel, complementary : complex ndarray, shape (F, F), optional
        Covariance and complementary covariance of transformed white noise
        on the grid (:func:`sidlib.estimation.common.noise_kernel`).  Given,
        the neighbouring frequencies' correlation is treated exactly
        (:func:`kernel_residual_covariance` with the smoothed power) and
        ``info_scale`` is not used; ``M_inv`` must then be the
        independent-frequency bound ``(2 Re Σ G^H S⁻¹ G)⁻¹``.
    cross : bool
        With ``kernel``: smooth the whole residual cross-spectral matrix
        ``v_o conj(v_p)``, not only the powers, so that residuals correlated
        between outputs (a gust seen by every output) are accounted for.
    leverage : bool
        With ``kernel``: divide each residual by ``sqrt(1 − h_ok)``, ``h_ok``
        the fraction of the noise at frequency ``k`` of output ``o`` that the
        fit absorbed (its leverage, scaled by ``F / F_eff`` for the
        correlated grid), before the spectrum is smoothed.  The fitted
        residuals are smallest exactly where the sensitivities, and a gust
        response, are largest (the rigid-body band), so a global
        degrees-of-freedom factor under-corrects there.  The result then
        needs no further degrees-of-freedom factor.

    Returns
    -------
    ndarray, shape (n_p, n_p)

    Notes
    -----
    Why the cross-spectrum matters: turbulence drives all outputs through
    the same state equation, so its residuals are coherent between them.
    On the rig's pitch model, whose ``V_T`` is identified from the
    kinematic link between θ and q, treating them as independent makes the
    corrected bound of ``V_T`` 2.5 times the Monte Carlo scatter and the
    one of ``m_q`` 0.7 of it (first-order gusts, 100 seeds; see
    :mod:`sidlib.estimation.output_error`).

    Even with the cross-spectrum and the leverage this sandwich stays
    optimistic for damping derivatives under turbulence (yaw ``n_r`` 0.64),
    because the fitted residuals at a resonance have lost the power the
    fit absorbed there; the frequency-domain estimators now report
    :func:`block_residual_covariance` instead.
    """
    from scipy.ndimage import uniform_filter1d  # scipy.ndimage costs ~0.2 s to import: load when used

    if window is None:
        window = int(2 * round(1.0 / max(info_scale, 1e-3))) + 1
    size = max(int(window), 1)
    if kernel is not None:
        if leverage:
            Kabs2 = np.sum(np.abs(kernel) ** 2)
            f_eff = float(np.real(np.trace(kernel)) ** 2 / Kabs2)
            h = np.real(np.einsum("ofp,pq,ofq->of", dv, M_inv, dv.conj())) / s[:, None]
            h = h * (v.shape[-1] / f_eff)
            v = v / np.sqrt(1.0 - np.clip(h, 0.0, 0.9))
        if cross:
            vv = v[:, None, :] * v[None, :, :].conj()                 # (o, p, F)
            P = (uniform_filter1d(vv.real, size=size, axis=-1, mode="nearest")
                 + 1j * uniform_filter1d(vv.imag, size=size, axis=-1, mode="nearest"))
        else:
            P = uniform_filter1d(np.abs(v) ** 2, size=size, axis=-1, mode="nearest")
        return kernel_residual_covariance(dv, s, M_inv, kernel, complementary=complementary,
                                          power=P)
    P = uniform_filter1d(np.abs(v) ** 2, size=size, axis=-1, mode="nearest")
    gw = dv / s[:, None, None]
    mid = 2.0 * info_scale * np.real(np.einsum("ofp,of,ofq->pq", gw.conj(), P, gw))
    return M_inv @ mid @ M_inv


@dataclass
class MLFit:
    """Outcome of :func:`minimize_ml` (internal; estimators wrap it).

    Attributes
    ----------
    theta : ndarray
        Estimates of the free parameters.
    cov : ndarray or None
        Cramér–Rao covariance (NaN where unidentifiable); None from
        ``minimize_ml(..., with_covariance=False)``.
    info : ndarray or None
        Fisher information matrix (None likewise).
    v, dv : ndarray
        Final residuals (n_out, N) and sensitivities (n_out, N, n_p).
    s : ndarray
        Final diagonal S_vv.
    cost : float
        Final Eq. 17 cost.
    cost_history : list of float
    iterations : int
    converged : bool
    reason : str
    unidentifiable : list of str
    at_bounds : list of str
        Parameters that end on a bound of the problem.
    """

    theta: np.ndarray
    cov: np.ndarray
    info: np.ndarray
    v: np.ndarray
    dv: np.ndarray
    s: np.ndarray
    cost: float
    cost_history: list = field(default_factory=list)
    iterations: int = 0
    converged: bool = False
    reason: str = ""
    unidentifiable: list = field(default_factory=list)
    at_bounds: list = field(default_factory=list)


def _project(theta, lo, hi):
    return np.minimum(np.maximum(theta, lo), hi)


def _scaled_solve(A, b, *, by_inverse=False):
    """Solve ``A x = b`` after scaling A to unit diagonal (least squares, rcond 1e-13).

    ``by_inverse`` (the frequency-domain fits): through the inverse of the
    scaled matrix when it provably has no singular value below 1e-13 of the
    largest, so that LAPACK's SVD least squares would truncate nothing and
    give the same solution to rounding: the scaled symmetric positive
    semi-definite A has ``σ_max ≤ tr = n`` and ``σ_min ≥ 1/‖A⁻¹‖_F``.  One
    small LAPACK call (~6 µs for 5 parameters) instead of the SVD's ~20 µs;
    the least squares otherwise, and always for the time-domain fits, whose
    rounding fem's roll optimum follows (see :func:`_weighted_normal`).
    """
    sc = np.sqrt(A.diagonal())
    As, bs = A / (sc[:, None] * sc), b / sc            # np.outer's products, without its call
    if by_inverse:
        try:
            Ai = np.linalg.inv(As)
        except np.linalg.LinAlgError:
            Ai = None
        if Ai is not None and np.sqrt(np.sum(Ai * Ai)) * A.shape[0] < 1e13:
            return (Ai @ bs) / sc
    return np.linalg.lstsq(As, bs, rcond=1e-13)[0] / sc


def _active_parameters(H, g, theta, problem):
    """Indices of the parameters a step may move, or ``(None, converged, reason)``.

    ``slice(None)`` stands for all of them (the usual case: no copies of H).

    A parameter is held for this step when its sensitivity is zero at the
    current point (e.g. a delay while its control derivative is still zero)
    or when it sits on a bound and the gradient pushes it outward.
    """
    d = H.diagonal()
    active = d > 1e-14 * max(float(d.max()), 1e-300)
    at_bound = ((theta <= problem.lower) & (g > 0)) | ((theta >= problem.upper) & (g < 0))
    active &= ~at_bound
    if active.all():
        return slice(None), False, ""           # every parameter: no index copies of H
    if active.any():
        return np.nonzero(active)[0], False, ""
    held = [problem.names[i] for i in np.nonzero(at_bound)[0]]
    if held:
        return None, True, f"constrained minimum: {', '.join(held)} at their bounds"
    return None, False, "no parameter has a nonzero sensitivity"


def _weighted_cost(v, w):
    """Σ v^H S⁻¹ v with S held fixed (``w = 1/s``)."""
    return float(_power(v) @ w)


def _damped_step(problem, theta, idx, Ha, ga, w, q0, lam, max_damping, gn=None):
    """One Levenberg–Marquardt-safeguarded Gauss–Newton step (Eqs. 22–23).

    Starts with the damping ``lam`` (0: a full Gauss–Newton step) and raises
    it tenfold until the weighted cost does not increase.  ``gn``, when given,
    is ``_scaled_solve(Ha, ga)`` already computed by the caller (the full
    Gauss–Newton step, reused for ``lam = 0``).

    Returns
    -------
    accepted : bool
    trial, v, dv : the new point and its residuals and sensitivities
    q : float
        Weighted cost at the new point.
    pw : ndarray (n_out,) or None
        Its residual power per output (:func:`_power`), for S_vv and the cost.
    lam : float
        Damping that was used.
    predicted : float
        Relative cost decrease the Gauss–Newton model predicted for the first
        step tried.
    """
    da = Ha.diagonal()
    predicted = None
    while True:
        try:
            step_a = -(gn if lam == 0 and gn is not None
                       else _scaled_solve(Ha + lam * np.diag(da), ga,
                                          by_inverse=problem.complex_residuals))
        except np.linalg.LinAlgError:
            step_a = np.zeros_like(ga)
        if predicted is None:
            predicted = float(-ga @ step_a) / q0 if q0 > 0 else 0.0
        if isinstance(idx, slice):          # every parameter moves: the step is step_a
            trial = _project(theta + step_a, problem.lower, problem.upper)
        else:
            step = np.zeros(theta.size)
            step[idx] = step_a
            trial = _project(theta + step, problem.lower, problem.upper)
        try:
            with np.errstate(all="ignore"):
                vt, dvt = problem.evaluate(trial)
            ok = bool(np.isfinite(vt).all() and np.isfinite(dvt).all())
        except (np.linalg.LinAlgError, FloatingPointError, OverflowError):
            ok, vt, dvt = False, None, None
        pw = _power(vt) if ok else None
        qt = float(pw @ w) if ok else np.inf
        if qt <= q0:
            return True, trial, vt, dvt, qt, lam, predicted, pw
        lam = 1e-3 if lam == 0 else lam * 10.0
        if lam > max_damping:
            return False, theta, None, None, np.inf, lam, predicted, None


def _finish(problem, theta, v, dv, s, history, it, converged, reason, *, on_singular, warn,
            with_covariance=True):
    """Information matrix, covariance and the :class:`MLFit` at the final point."""
    if not converged and warn:
        warnings.warn(f"estimation did not converge: {reason}", ConvergenceWarning, stacklevel=4)
    M = cov = None
    bad = []
    if with_covariance:
        M = information_matrix(dv, s, complex_residuals=problem.complex_residuals,
                               info_scale=problem.info_scale)
        cov, bad = covariance(M, list(problem.names), on_singular=on_singular)
    pinned = [problem.names[i] for i in
              np.flatnonzero((theta <= problem.lower) | (theta >= problem.upper))]
    return MLFit(theta=theta, cov=cov, info=M, v=v, dv=dv, s=s, cost=history[-1],
                 cost_history=history, iterations=it, converged=converged, reason=reason,
                 unidentifiable=bad, at_bounds=pinned)


def minimize_ml(problem, theta0, *, tol=1e-6, max_iter=50, s_vv=None, on_singular="raise",
                max_damping=1e8, warn=True, with_covariance=True):
    """Minimise the ML cost (Eq. 17) by modified Newton–Raphson with LM safeguard.

    Parameters
    ----------
    problem : MLProblem
        Residual function, names, bounds, sensitivities.
    theta0 : array_like, shape (n_p,)
        Starting values of the free parameters.  They need not satisfy the
        bounds (e.g. all-zero starting values): every step is projected onto
        them.
    tol : float
        Stop when the relative change of the cost ``Σ v^H S⁻¹ v`` (S held at
        its current estimate) between iterations falls below ``tol`` — the
        paper's rule (Sec. VI.C) — or when the Gauss–Newton model predicts a
        change below ``tol / 2`` for the next step (which saves evaluating
        a step that cannot matter).
    max_iter : int
        Iteration limit; reaching it returns ``converged=False``.
    s_vv : array_like, shape (n_out,), optional
        Known noise variances/PSDs; by default S_vv is re-estimated from the
        residuals at every iteration (Eq. 21, diagonal), which makes the
        iteration minimise the concentrated likelihood ``N ln|S_vv(θ)|``.
    on_singular : {"raise", "warn"}
        What to do with a singular information matrix at the solution (see
        :func:`covariance`).
    max_damping : float
        Largest Levenberg–Marquardt damping tried before giving up.
    warn : bool
        Issue a :class:`~sidlib.exceptions.ConvergenceWarning` when not
        converged.
    with_covariance : bool
        Compute the information matrix and the covariance at the end (and
        check identifiability).  ``False`` for a fit that only gives
        starting values (fdoe's fdee start): ``cov`` and ``info`` are None.

    Returns
    -------
    MLFit

    Raises
    ------
    EstimationError
        When the residuals are not finite at the starting values.

    Notes
    -----
    Each iteration solves ``(H + λ diag H) Δθ = −g`` with ``H = Re Σ G^H S⁻¹
    G`` and ``g = Re Σ G^H S⁻¹ v`` (Eq. 23 with the Gauss–Newton Hessian),
    λ = 0 unless the full step fails to lower the cost
    (:func:`_damped_step`).  Parameters whose sensitivity is zero at the
    current point are held for that step (:func:`_active_parameters`).
    """
    # a start outside the bounds (fdee's estimate of a bounded model, say) is moved onto
    # them: a fit in which no step lowers the cost would otherwise return it as the answer
    theta = _project(np.asarray(theta0, dtype=float), problem.lower, problem.upper)
    fixed_s = None if s_vv is None else np.asarray(s_vv, dtype=float)

    def noise(pw):
        return fixed_s if fixed_s is not None else _noise_from_power(pw, N)

    def cost(pw, s):                  # ml_cost from the residual powers
        return float(pw @ (1.0 / s) + N * np.sum(np.log(s)))

    v, dv = problem.evaluate(theta)
    if not np.isfinite(v).all():
        raise EstimationError("the residuals are not finite at the starting values")
    N = v.shape[-1]
    # the residuals' power per output, once per point: S_vv, the cost and the
    # weighted cost all come from it (issue 12: a handful of passes fewer)
    pw = _power(v)
    s = noise(pw)
    history = [cost(pw, s)]
    lam = 0.0
    converged, reason, it = False, "", 0
    for it in range(1, max_iter + 1):
        w = 1.0 / s
        H, g = _weighted_normal(v, dv, w)
        q0 = float(pw @ w)
        idx, converged, reason = _active_parameters(H, g, theta, problem)
        if idx is None:
            break
        Ha, ga = (H, g) if isinstance(idx, slice) else (H[np.ix_(idx, idx)], g[idx])
        gn = None
        if lam == 0.0 and it > 1:
            # Gauss-Newton model of the next step: stop when it promises less than tol
            # also the step itself, if it is taken
            gn = _scaled_solve(Ha, ga, by_inverse=problem.complex_residuals)
            pred = float(ga @ gn) / q0 if q0 > 0 else 0.0
            if 0.0 <= pred < 0.5 * tol:
                converged = True
                reason = (f"predicted relative cost change {pred:.2e} of the next step "
                          f"below tol {tol:g}")
                break
        accepted, trial, vt, dvt, qt, lam, predicted, pwt = _damped_step(
            problem, theta, idx, Ha, ga, w, q0, lam, max_damping, gn)
        if not accepted:
            if predicted is not None and predicted < max(tol, 1e-10):
                # the model predicts no worthwhile decrease: the minimum, to precision
                converged = True
                reason = "no further decrease of the cost (minimum reached to working precision)"
            else:
                reason = ("no step lowers the cost although the gradient is not small "
                          f"(predicted relative decrease {predicted:.2e})")
            break
        rel = (q0 - qt) / q0 if q0 > 0 else 0.0
        theta, v, dv, pw = trial, vt, dvt, pwt
        s = noise(pw)
        history.append(cost(pw, s))
        lam = 0.0 if lam < 1e-4 else lam / 10.0
        if not np.isfinite(theta).all() or np.abs(theta).max() > 1e12:
            reason = "diverged: parameters left any reasonable range"
            break
        if rel < tol:
            converged = True
            reason = f"relative cost change {rel:.2e} below tol {tol:g}"
            break
    else:
        reason = f"max_iter={max_iter} reached before the relative cost change fell below {tol:g}"
    return _finish(problem, theta, v, dv, s, history, it, converged, reason,
                   on_singular=on_singular, warn=warn, with_covariance=with_covariance)
