"""Frequency-domain equation error with per-input time delays (Eqs. 18–19).

The state equations are fitted directly: with the states reconstructed from
the measured outputs, ``x̃ = C⁻¹ (z̃ − D ũe)`` (the rig models have a square,
fixed C), the measured state derivatives are ``jω x̃`` (Eq. 18) and the
residuals

    ṽ(ω_k) = jω_k x̃(ω_k) − A x̃(ω_k) − B ũ(ω_k) e^{−jω_k τ}          (Eq. 19)

are minimised in the ML sense, one noise PSD per state equation.

* Without free delays and with matrices affine in the parameters (every rig
  model) the residuals are linear in the parameters: the estimate is the
  closed-form weighted least-squares solution (two passes to estimate
  S_vv), no iteration and no starting values.
* With free delays the problem is nonlinear and is solved by the modified
  Newton–Raphson core from all-zero starting values, as in the paper.  The
  cost is periodic-like in τ (period about 1/f_max), so by default a coarse
  grid search over each delay, solving the linear sub-problem for the other
  parameters at every grid point, gives the delay's starting value first
  (``delay_start="grid"``); the derivatives still start from zero.
  ``delay_start="zero"`` starts the delays at zero too.

Models whose C is not square and fixed (e.g. a transfer function with one
output) are fitted in transfer-function form instead when they are
single-input single-output: with ``d(s) = det(sI − A)`` and ``n(s) =
det(sI − A + BC) − d(s) + D d(s)`` the residual is ``d(jω) z̃ − n(jω) ũ
e^{−jωτ}`` (Levy's equation error), again linear in the coefficients of a
canonical-form model.

References
----------
Klein & Morelli, *Aircraft System Identification*, sec. 7.2 (equation error
in the frequency domain); Levy, E. C., IRE Trans. Automatic Control, 1959.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .. import mle
from .._cache import BoundedCache
from .._grid import DELAY_GRID_RTOL, first_off_step
from .._threads import single_blas_thread
from ..exceptions import EstimationError
from .common import (ParamMap, end_phase, frequency_data, frequency_result, input_rule_change,
                     warn_if_end_terms_matter, warn_if_intersample_matters, warn_unless_at_rest)

__all__ = ["equation_error_fit", "fdee"]


class StructureError(EstimationError):
    """Equation error does not apply to the model's structure (the states not
    reconstructible from the outputs: C not square, not fixed or singular,
    and not single-input single-output)."""


class _StateEE:
    """Eq. 19 residuals and their analytic sensitivities."""

    def __init__(self, pm, fd):
        self.pm, self.fd = pm, fd
        self.jw = 1j * fd.omega_rad_s
        th = pm.start()
        C = pm.matrices(th)[2]
        if C.shape[0] != C.shape[1]:
            raise StructureError(f"model {pm.m.name}: equation error needs as many outputs as "
                                 f"states (C is {C.shape[0]}x{C.shape[1]})")
        dC = pm.jacobians(th)[2]
        if np.any(dC):
            bad = [pm.names[i] for i in range(len(pm.names)) if np.any(dC[i])]
            raise StructureError(f"model {pm.m.name}: equation error needs a fixed C; "
                                 f"{bad} enter C")
        if np.linalg.cond(C) > 1e12:
            raise StructureError(f"model {pm.m.name}: C is singular, the states cannot be "
                                 "reconstructed from the outputs")
        self.Cinv = np.linalg.inv(C)
        self._X0 = self.Cinv @ fd.Z
        self.names = [f"{s}_dot" for s in pm.m.states]
        self.measured = None
        self._dAX = None                # (dA, dA X) when both are constant
        self._has_d = None              # (dD, whether D or dD is nonzero) for a constant dD
        self._zdot0 = None              # jω x̃ of the states from the data (no D term)

    def on(self, fd):
        """The same residuals on other transforms of the same grid (checks done once)."""
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        new.fd, new._X0, new.measured, new._dAX = fd, self.Cinv @ fd.Z, None, None
        new._zdot0 = None
        return new

    def grid_parts(self, th, lin_idx):
        """The delay grid's ``[J_lin | v]`` parts at ``th`` (delays zero), or None.

        What :func:`_delay_grid_start` gets from evaluating the residuals on
        the transforms with the inputs zeroed (the outputs' part) and with
        the outputs and the other inputs zeroed (each input's part), computed
        from those parts' only nonzero terms: ``[−dA x | jω x − A x]`` and
        ``[−dB_m ũ_m | −B_m ũ_m]``.  The same operations on the same numbers
        as the two evaluations (their other terms are exact zeros), so the
        same bits (tests/test_fast_paths.py), without the evaluations'
        copies of the data and of this object.  None when ``D`` enters (the
        states then depend on the inputs): the evaluations decide.

        Parameters
        ----------
        th : ndarray (n_p,)
            Parameters, the delays zero.
        lin_idx : list of int
            The linear parameters' indices.

        Returns
        -------
        (z_part, parts) or None
            complex ndarrays (r, F, q + 1), ``parts`` one per input.
        """
        pm, fd, jw = self.pm, self.fd, self.jw
        A, B, _, D = pm.matrices(th)
        dA, dB, _, dD = pm.jacobians(th)
        if np.any(D) or np.any(dD):
            return None
        X = self._X0
        q = len(lin_idx)
        z_part = np.empty(X.shape + (q + 1,), complex)
        z_part[..., :q] = -np.matmul(dA[lin_idx], X).transpose(1, 2, 0)
        z_part[..., q] = jw * X - A @ X
        parts = []
        for m in range(fd.U.shape[0]):
            Um = np.zeros_like(fd.U)
            Um[m] = fd.U[m]
            part = np.empty_like(z_part)
            part[..., :q] = -np.matmul(dB[lin_idx], Um).transpose(1, 2, 0)
            part[..., q] = -(B @ Um)
            parts.append(part)
        return z_part, parts

    def __call__(self, th):
        pm, fd, jw = self.pm, self.fd, self.jw
        A, B, _, D = pm.matrices(th)
        dA, dB, _, dD = pm.jacobians(th)
        tau = pm.delays(th)
        Ue = fd.U * np.exp(-np.outer(tau, jw)) if np.any(tau) else fd.U
        if self._has_d is not None and self._has_d[0] is dD:
            has_d = self._has_d[1]      # dD constant (an affine model): D is too where it is 0
        else:
            has_d = bool(np.any(D) or np.any(dD))
            self._has_d = (dD, has_d)
        X = self.Cinv @ (fd.Z - D @ Ue) if has_d else self._X0      # (n, F)
        # dv = -(dA x + dB ue + B due) + (jw - A) dx          (p, n, F)
        if has_d:
            dAX = np.matmul(dA, X)
        elif self._dAX is not None and self._dAX[0] is dA:
            dAX = self._dAX[1]          # constant: the states from the data, dA of an affine model
        else:
            dAX = np.matmul(dA, X)
            self._dAX = (dA, dAX)
        dv = -(dAX + np.matmul(dB, Ue))
        if pm.delay_free:
            dUe = pm.delay_jac[:, :, None] * (-jw * Ue)[None]         # (p, m, F)
            dv = dv - np.matmul(B, dUe)
        if has_d:
            dX = -np.matmul(self.Cinv, np.matmul(dD, Ue)
                            + (np.matmul(D, dUe) if pm.delay_free else 0.0))
            dv = dv + jw * dX - np.matmul(A, dX)
        if has_d:
            zdot = jw * X
        else:                           # the states from the data alone: the same every call
            if self._zdot0 is None:
                self._zdot0 = jw * X
            zdot = self._zdot0
        v = zdot - A @ X - B @ Ue
        self.measured = zdot
        return v, np.ascontiguousarray(dv.transpose(1, 2, 0))     # parameters last


def _charpoly(A, dA):
    """Coefficients of det(sI − A), highest power first, and their derivatives.

    Faddeev–LeVerrier: ``M_k = A M_{k-1} + c_{k-1} I``, ``c_k = −tr(A M_k)/k``,
    differentiated term by term, so the derivatives by every parameter are
    exact and come in the same n small steps (numpy.poly goes through the
    eigenvalues and has no derivatives; written by hand for that).  Fine for
    the low orders of transfer-function models.

    Parameters
    ----------
    A : ndarray (n, n)
        State matrix.
    dA : ndarray (p, n, n)
        Its derivatives by the parameters.

    Returns
    -------
    c : ndarray (n + 1,)
        ``[1, c_1, ..., c_n]``.
    dc : ndarray (p, n + 1)
        Their derivatives.
    """
    n = A.shape[0]
    c = np.zeros(n + 1)
    dc = np.zeros((dA.shape[0], n + 1))
    c[0] = 1.0
    M = np.zeros_like(A)
    dM = np.zeros_like(dA)
    eye = np.eye(n)
    for k in range(1, n + 1):
        dM = np.matmul(dA, M) + np.matmul(A, dM) + dc[:, k - 1, None, None] * eye
        M = A @ M + c[k - 1] * eye
        c[k] = -np.trace(A @ M) / k
        dc[:, k] = -(np.einsum("pij,ji->p", dA, M) + np.einsum("ij,pji->p", A, dM)) / k
    return c, dc


class _TransferEE:
    """Levy equation error d(jω) z̃ − n(jω) ũ e^{−jωτ} for SISO models.

    ``d`` and ``n`` are polynomials in jω.  For a transfer-function model
    their coefficients are the parameters (:meth:`LinearModel.
    _transfer_polynomials`): the polynomials, evaluated directly in jω, and
    their constant sensitivities come without any matrix arithmetic, and the
    residuals are affine in them by construction (:attr:`affine`).  For other
    SISO models the coefficients and their analytic derivatives come from the
    state-space matrices (:func:`_charpoly`, the general path).
    """

    def __init__(self, pm, fd, *, structure=True):
        if pm.m.n_inputs != 1 or pm.m.n_outputs != 1:
            raise StructureError(
                f"model {pm.m.name}: equation error needs C square and fixed (states from "
                "outputs) or a single-input single-output model")
        self.pm, self.fd = pm, fd
        self.jw = 1j * fd.omega_rad_s
        n = pm.m.n_states
        self.P = self.jw[:, None] ** np.arange(n, -1, -1)                  # (F, n+1)
        self.names = [f"{pm.m.outputs[0]}_eq"]
        self.delay_idx = [pm.names.index(k) for k in pm.delay_free]
        self.measured = None
        tf = pm.m._transfer_polynomials() if structure else None
        #: whether the residuals are affine in the non-delay parameters by construction
        #: (None: not known from the structure, test numerically)
        self.affine = None
        if tf is not None:
            base, S = tf
            self._base, self._S = base, S
            self._Pbase = self.P @ base.T                                 # (F, 2): d, n
            self._PS = np.matmul(self.P, S)                               # (2, F, p)
            self.affine = True

    def on(self, fd):
        """The same residuals on other transforms of the same grid."""
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        new.fd, new.measured = fd, None
        return new

    def _polys(self, th):
        """den, num (n+1,) and their derivatives (p, n+1)."""
        if self.affine:
            base, S = self._base, self._S
            return (base[0] + S[0] @ th, base[1] + S[1] @ th, S[0].T, S[1].T)
        A, B, C, D = self.pm.matrices(th)
        dA, dB, dC, dD = self.pm.jacobians(th)
        den, dden = _charpoly(A, dA)
        # det(sI − A + BC) − d(s) = d(s) C (sI − A)⁻¹ B (matrix determinant lemma)
        e, de = _charpoly(A - B @ C, dA - np.matmul(dB, C) - np.matmul(B, dC))
        d0, dd0 = D[0, 0], dD[:, 0, 0]
        num = e - den + d0 * den
        dnum = de - dden + dd0[:, None] * den + d0 * dden
        return den, num, dden, dnum

    def __call__(self, th):
        pm, fd, jw = self.pm, self.fd, self.jw
        tau = pm.delays(th)
        Ue = fd.U[0] * np.exp(-1j * fd.omega_rad_s * tau[0])
        Z = fd.Z[0]
        if self.affine:
            # the polynomials in jω directly: d(jω) = P base_d + (P S_d) θ, likewise n
            PS = self._PS
            dval = self._Pbase[:, 0] + PS[0] @ th
            nval = self._Pbase[:, 1] + PS[1] @ th
            dv = (PS[0] * Z[:, None] - PS[1] * Ue[:, None])[None]
        else:
            den, num, dden, dnum = self._polys(th)
            dval = self.P @ den
            nval = self.P @ num
            dv = ((self.P @ dden.T) * Z[:, None] - (self.P @ dnum.T) * Ue[:, None])[None]
        v = dval * Z - nval * Ue
        for i in self.delay_idx:
            dv[0, :, i] = nval * jw * Ue * pm.delay_jac[i, 0]
        self.measured = (dval * Z)[None]
        return v[None], dv


def _affine_solve(jac, th0, idx, n_pass=2):
    """Weighted least squares for residuals affine in ``th[idx]``; S_vv re-estimated.

    Returns the solution and the concentrated cost Σ ln s_j at it.
    """
    v0, dv = jac(th0)
    J = dv[..., idx]                                      # (r, F, q)
    H0 = np.real(np.einsum("rfp,rfq->rpq", J.conj(), J))  # per-output normal pieces
    g0 = np.real(np.einsum("rfp,rf->rp", J.conj(), v0))
    s = mle.estimate_noise(v0)
    delta = np.zeros(len(idx))
    for _ in range(n_pass):
        w = 1.0 / s
        H = np.tensordot(w, H0, axes=1)
        g = w @ g0
        d = np.sqrt(np.diag(H))
        d[d == 0] = 1.0
        delta = -np.linalg.lstsq(H / np.outer(d, d), g / d, rcond=1e-13)[0] / d
        v = v0 + J @ delta
        s = mle.estimate_noise(v)
    th = th0.copy()
    th[idx] = th0[idx] + delta
    return th, float(np.sum(np.log(s)))


def _is_affine(jac, th, idx):
    """Second-difference test of the residuals along random directions in th[idx]."""
    rng = np.random.default_rng(7)
    v0, _ = jac(th)
    for _ in range(2):
        d = np.zeros_like(th)
        d[idx] = rng.normal(size=len(idx)) * (1.0 + np.abs(th[idx]))
        vp, _ = jac(th + d)
        vm, _ = jac(th - d)
        scale = 1.0 + np.abs(vp).max() + np.abs(vm).max()
        if np.abs(vp + vm - 2 * v0).max() > 1e-8 * scale:
            return False
    return True


#: The delay grids' phases of the last few grids and bands (:func:`_phases`).
_PHASES = BoundedCache(8)


def _phases(grid, jw):
    """``e^{-jω τ_g}`` (G, F) over a grid of delays (read-only, kept for the last few grids).

    On a uniform grid as powers of one step's phase (a cumulative product:
    one complex exponential per frequency instead of G; the grid search
    compares costs, which the rounding of G products does not reorder).
    A campaign's fits, and every fdoe start on one record length, search
    the same grid on the same band: the table is built once (issue 12).
    """
    grid = np.asarray(grid, float)
    return _PHASES.get((grid.tobytes(), np.asarray(jw).tobytes()), lambda: _build_phases(grid, jw))


def _build_phases(grid, jw):
    if grid.size > 2:
        step, bad = first_off_step(grid, rtol=DELAY_GRID_RTOL)
        if bad is None:
            E = np.empty((grid.size, jw.size), complex)
            E[0] = np.exp(-jw * grid[0])
            E[1:] = np.exp(-jw * step)
            return np.cumprod(E, axis=0, out=E)
    return np.exp(-np.outer(grid, jw))


def _batched_step(H, g):
    """Least-squares steps ``−H⁻¹ g`` of a batch (G, q, q), (G, q), H scaled to unit diagonal."""
    d = np.sqrt(np.einsum("gpp->gp", H))
    d[d == 0] = 1.0
    Hs = H / (d[:, :, None] * d[:, None, :]) + 1e-12 * np.eye(H.shape[-1])
    return -np.linalg.solve(Hs, (g / d)[..., None])[..., 0] / d


def _grid_costs_direct(v, J, *, with_delta=False):
    """Concentrated costs Σ_r ln s_r of the linear sub-problem at every grid point.

    The general path: ``v`` (G, r, F) and ``J`` (G, r, F, q), the residuals
    and their sensitivities to the linear parameters at each of G grid
    points, two weighted least-squares passes with S_vv re-estimated.

    Returns
    -------
    ndarray (G,)
        With ``with_delta`` also the solutions (G, q), the second pass's.
    """
    s = np.mean(np.abs(v) ** 2, axis=-1)                                # (G, r)
    G, r, F, q = J.shape
    Jf = J.reshape(G, r * F, q)
    for _ in range(2):
        # Σ_r w_r J_r^H J_r and Σ_r w_r J_r^H v_r for every grid point: batched BLAS
        JwH = (J.conj() * (1.0 / s)[:, :, None, None]).reshape(G, r * F, q).transpose(0, 2, 1)
        H = np.real(JwH @ Jf)
        g = np.real(JwH @ v.reshape(G, r * F, 1))[..., 0]
        delta = _batched_step(H, g)
        vv = v + (Jf @ delta[:, :, None]).reshape(v.shape)      # BLAS, not einsum
        s = np.mean(np.abs(vv) ** 2, axis=-1)
    cost = np.sum(np.log(s), axis=-1)
    return (cost, delta) if with_delta else cost


#: :func:`_grid_costs_gram` falls back to the general path when a grid point's
#: fit leaves less than this fraction of the residual power (the expanded
#: quadratic form would lose more than ~8 of its 16 digits to cancellation).
_GRAM_MIN_POWER = 1e-8


def _grid_costs_gram(P, Q, E, *, with_delta=False):
    """The costs of :func:`_grid_costs_direct` from Gram matrices, or None.

    With the searched input's part ``Q`` and the rest ``P`` (both (r, F, q +
    1): sensitivities, then residuals), the augmented rows at grid point g
    are ``a = P + Q e_g`` with ``|e_g| = 1``, so per output

        Re Σ_f a^H a = Re Σ_f (P^H P + Q^H Q) + X + Xᵀ,   X = Re Σ_f e_g(f) P̄_f Q_fᵀ,

    one (G, F) @ (F, r (q+1)²) product for every grid point at once instead
    of forming the (G, r, F, q) sensitivities; the least-squares passes and
    the residual power after each follow from these (q+1)² numbers
    (``|v + J δ|² = v^H v + 2 δᵀ Re J^H v + δᵀ Re J^H J δ``).  The same sums
    to rounding in another order (written by hand: a projection of this
    structure is in no library); the grid search only compares the costs.
    None when a grid point's fit would leave less than :data:`_GRAM_MIN_POWER`
    of the residual power (cancellation; the caller takes the general path).

    Parameters
    ----------
    P, Q : complex ndarray (r, F, q + 1)
        ``[J | v]`` without the searched input, and that input's part at
        zero delay.
    E : complex ndarray (G, F)
        ``e^{-jω τ_g}`` over the grid.
    with_delta : bool
        Also return the solutions (G, q) of the second pass.

    Returns
    -------
    ndarray (G,) or None
        (or ``(costs, solutions)`` with ``with_delta``)
    """
    r, F, q1 = P.shape
    q = q1 - 1
    C0 = (np.matmul(P.conj().transpose(0, 2, 1), P)
          + np.matmul(Q.conj().transpose(0, 2, 1), Q)).real                # (r, q1, q1)
    O = (P.conj()[..., :, None] * Q[..., None, :]).transpose(1, 0, 2, 3).reshape(F, -1)
    X = (E @ O).real.reshape(E.shape[0], r, q1, q1)
    M = C0[None] + X + X.transpose(0, 1, 3, 2)                              # (G, r, q1, q1)
    JJ, Jv, vv = M[..., :q, :q], M[..., :q, q], M[..., q, q]                # per output
    s = vv / F
    for _ in range(2):
        w = 1.0 / s                                                         # (G, r)
        delta = _batched_step(np.einsum("gr,grpq->gpq", w, JJ), np.einsum("gr,grp->gp", w, Jv))
        power = (vv + 2.0 * np.einsum("grp,gp->gr", Jv, delta)
                 + np.einsum("gp,grpq,gq->gr", delta, JJ, delta))
        if not np.all(power > _GRAM_MIN_POWER * vv):
            return None
        s = power / F
    cost = np.sum(np.log(s), axis=-1)
    return (cost, delta) if with_delta else cost


#: How many times finer a refined start's default delay grid is (:func:`_delay_grid_start`).
_REFINE_FACTOR = 4


def _grid_costs(P, Q, E):
    """Costs and solutions (:func:`_grid_costs_gram`, or :func:`_grid_costs_direct` where it declines)."""
    out = _grid_costs_gram(P, Q, E, with_delta=True)
    if out is None:
        a = P[None] + Q[None] * E[:, None, :, None]                           # (G, r, F, q+1)
        out = _grid_costs_direct(a[..., -1], a[..., :-1], with_delta=True)
    return out


def _delay_grid_start(make_ee, data, th0, lin_idx, delay_idx, pm, grid_s=None, *,
                      refine=False, direct=None):
    # make_ee(FrequencyData) -> the residual object on those transforms
    """Coarse grid over each delay with the linear sub-problem solved at every point.

    Equation-error residuals are linear in the data, ``v = v_z + Σ_m v_{u_m}
    e^{-jωτ_m}`` with each part affine in the other parameters, so the parts
    are evaluated once and every grid point is a small batched weighted
    least-squares problem (:func:`_grid_costs_gram`, or
    :func:`_grid_costs_direct` where that one declines).  One coordinate
    pass over the delays.

    ``refine=True`` (fdoe's start, issue 12): the default grid
    :data:`_REFINE_FACTOR` times finer (one larger small product: cheaper
    than a second grid around the best point, measured), so that Newton
    starts within a fraction of the coarse step of the delay instead of up
    to half of it (0.25/f_max: 0.23 s on a 1 Hz band, where the full
    Gauss-Newton steps from the coarse point fail and the damping costs
    evaluations); and the linear parameters are returned as the
    sub-problem's solution at the last delay's best point (with every other
    delay at its chosen value), which the grid has computed already.
    """
    th = th0.copy()
    base = th.copy()
    base[delay_idx] = 0.0
    zeroU = np.zeros_like(data.U)

    def augmented(vJ):               # [J_lin | v], (r, F, q + 1)
        v, J = vJ
        return np.concatenate([J[..., lin_idx], v[..., None]], axis=-1).astype(complex)

    got = direct(base, lin_idx) if direct is not None else None
    if got is not None:
        z_part, parts = got
    else:
        z_part = augmented(make_ee(dataclasses.replace(data, U=zeroU))(base))
        parts = []
        for m in range(data.U.shape[0]):
            Um = zeroU.copy()
            Um[m] = data.U[m]
            parts.append(augmented(make_ee(dataclasses.replace(data, U=Um,
                                                               Z=np.zeros_like(data.Z)))(base)))
    jw = 1j * data.omega_rad_s
    f_max = data.band_hz[1]
    for j in delay_idx:
        mj = int(np.argmax(pm.delay_jac[j]))
        lo = max(pm.lower[j], 0.0)
        hi = min(pm.upper[j], lo + 1.0)
        step = 0.25 / f_max / (_REFINE_FACTOR if refine else 1)
        grid = (np.arange(lo, hi + 1e-12, step) if grid_s is None
                else np.asarray(grid_s, float))
        tau = pm.delays(th)
        P = z_part
        for m, part in enumerate(parts):
            if m != mj:
                P = P + part * np.exp(-jw * tau[m])[None, :, None]
        cost, delta = _grid_costs(P, parts[mj], _phases(grid, jw))           # (G,), (G, q)
        k = int(np.argmin(cost))
        th[j] = grid[k]
        if refine:
            th[lin_idx] = base[lin_idx] + delta[k]
    return th


@single_blas_thread
def fdee(t_s=None, u=None, z=None, model=None, *, data=None, band_hz=None, df_hz=0.02,
         start=None, free=None, delay_start="grid", delay_grid_s=None, tol=1e-6, max_iter=100,
         on_singular="raise", name="", model_name=None, reference=None, time_response=True,
         warn=True, servo_inputs=None):
    """Frequency-domain equation-error estimation (Eqs. 18–19).

    Parameters
    ----------
    t_s : array_like (N,), s
        Uniform sample times (or give ``data``).
    u : array_like (n_inputs, N), DataFrame or dict
        Inputs, SI, before the delays.
    z : array_like (n_outputs, N), DataFrame or dict
        Measured outputs, SI.
    model : sidlib.models.LinearModel
        A model with square fixed C (states from outputs), or a SISO model
        (transfer-function form).
    data : FrequencyData, optional
        An already transformed record.
    band_hz : (float, float), Hz, optional
        Band; default ``(2/T, 3 Hz)``.
    df_hz : float, Hz
        Resolution.
    start : mapping, optional
        Starting values; default **zero** for every free parameter.
    free : list of str, optional
        Parameters to estimate (default the model's free ones).
    delay_start : {"grid", "zero"}
        Starting value of free delays: the best point of a coarse grid
        search on the linear sub-problem (default), or zero.
    delay_grid_s : array_like, s, optional
        Grid for the delay search (default 0 to 1 s in steps of a quarter
        period of the highest frequency, 0.25/f_max).
    tol : float
        Relative cost change for convergence.
    max_iter : int
        Iteration limit.
    on_singular : {"raise", "warn"}
        Singular information matrix handling.
    name, model_name : str
        Names for the result.
    reference : dict, optional
        Reference columns for ``summary()``.
    time_response : bool
        Simulate the fitted model over the record for the result.
    warn : bool
        Warn when not converged.
    servo_inputs : sequence, optional
        Per input, the servo it was computed through, or False (see
        :func:`~sidlib.estimation.output_error.fdoe`).

    Returns
    -------
    sidlib.results.EstimationResult
        ``method="fdee"``; ``noise`` and ``residuals_f`` per state equation
        (``w_dot``, ``q_dot`` ...); ``info["intersample_shift"]`` as fdoe's.

    Raises
    ------
    EstimationError
        When the states cannot be reconstructed and the model is not SISO.

    Examples
    --------
    The pitch model of Eq. 2 from clean data (a 3-2-1-1 through the paper's
    servo), the derivatives from zero:

    >>> import numpy as np, sidlib as sid
    >>> m = sid.models.pitch_model(30.0)
    >>> t = np.arange(0, 12, 0.01)
    >>> cmd = np.deg2rad(sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.3, amplitude=1.5))
    >>> eta = sid.actuator.PAPER_SERVO.simulate(t, cmd)
    >>> z = m.simulate(t, eta[None])
    >>> r = sid.estimation.fdee(t, eta[None], z, m)
    >>> r.params.round(2).to_dict()
    {'V_T': 29.04, 'm_w': -1.79, 'm_q': -3.79, 'm_eta': -2.13, 'tau_eta': 0.31}
    """
    if model is None:
        raise EstimationError("fdee needs a model")
    if data is None:
        data = frequency_data(t_s, u, z, model, band_hz=band_hz, df_hz=df_hz)
    warned = warn and warn_unless_at_rest(data, model, "fdee")
    free = list(model.free_names if free is None else free)
    pm = ParamMap(model, free)
    fit, ee = equation_error_fit(pm, data, start=start, delay_start=delay_start,
                        delay_grid_s=delay_grid_s, tol=tol, max_iter=max_iter,
                        on_singular=on_singular, warn=warn)
    res = frequency_result(fit, list(pm.names), pm, data, model, method="fdee", name=name,
                           model_name=model_name, reference=reference,
                           time_response=time_response, n_model=len(pm.names),
                           noise_names=ee.names, Zf=ee.measured, Yf=ee.measured - fit.v,
                           end_terms=_end_sensitivity(ee, data),
                           input_change=_equation_change(ee, fit.theta, data, servo_inputs))
    if warn and not warned:
        warn_if_end_terms_matter(res, "fdee")
    if warn:
        warn_if_intersample_matters(res, "fdee", getattr(data.transform, "dt", float("nan")),
                                    servo_inputs)
    return res


def _equation_change(ee, th, fd, known):
    """The equation residuals' change at ``th`` for the input read linear between samples
    (:func:`~sidlib.estimation.common.input_rule_change`), or None.

    The residuals are linear in the transforms: their value on the input's
    change with the outputs zeroed is the change; for the state equations
    without a D term (the states from the outputs alone) that is ``−B δũ
    e^{-jωτ}``, formed directly.
    """
    dU = input_rule_change(fd, known)
    if dU is None:
        return None
    if isinstance(ee, _StateEE):
        _, B, _, D = ee.pm.matrices(th)
        if not np.any(D):
            tau = ee.pm.delays(th)
            return -(B @ (dU * np.exp(-np.outer(tau, ee.jw)) if np.any(tau) else dU))
    return ee.on(dataclasses.replace(fd, U=dU, Z=np.zeros_like(fd.Z)))(th)[0]


def _end_sensitivity(ee, fd):
    """The equation residuals' sensitivity to the end state: (n, n_eq, F).

    The state equations (Eq. 19) miss ``x(T) e^{-jωT}`` one state each; the
    transfer-function form ``d(jω) z̃ − n(jω) ũ`` misses ``C adj(jωI − A)
    x(T) e^{-jωT}``, a polynomial in ``jω`` of degree below the model's order.
    """
    e = end_phase(fd)
    n = ee.pm.m.n_states
    if isinstance(ee, _StateEE):
        return np.eye(n)[:, :, None] * e
    s = fd.f_hz / fd.f_hz[-1]                    # jω scaled: columns of like size
    return ((1j * s) ** np.arange(n)[:, None] * e)[:, None, :]


def equation_error_fit(pm, data, *, start=None, delay_start="grid", delay_grid_s=None, tol=1e-6,
              max_iter=100, on_singular="raise", warn=True, with_covariance=True,
              refined_start=False):
    """The equation-error fit itself, without the result assembly.

    Parameters
    ----------
    pm : ParamMap
        The model's free-parameter map.
    data : FrequencyData
        The transformed record.
    start : mapping or EstimationResult, optional
        Starting values (default zero for every free parameter).
    delay_start : {"grid", "zero"}
        Starting value of free delays (see :func:`fdee`).
    delay_grid_s : array_like, s, optional
        Grid for the delay search.
    tol : float
        Relative cost change for convergence.
    max_iter : int
        Iteration limit.
    on_singular : {"raise", "warn"}
        Singular information matrix handling.
    warn : bool
        Warn when not converged.
    with_covariance : bool
        Compute the information matrix and covariance (``False``: starting
        values only, ``fit.cov`` and ``fit.info`` None).
    refined_start : bool
        For a starting value only (fdoe's): with free delays on the grid
        search, search each delay on a grid four times finer (the default
        grid only) and start the other parameters from the linear sub-problem's solution
        at those delays instead of ``start``.  The same minimum, reached in
        fewer Newton iterations (issue 12: 6 → 3 on a transfer-function
        case, 4 → 2 on the rig's pitch record); the cost history no longer
        starts at ``start``, which is why fdee itself (the paper's method)
        keeps the plain start.  Without free delays, or with
        ``delay_start="zero"``, it changes nothing.

    Returns
    -------
    fit : sidlib.mle.MLFit
    residuals : callable
        The equation-error residual object (its ``names``, ``measured``;
        with ``refined_start`` its ``measured`` is that of its last
        evaluation, not necessarily at the estimate).
    """
    try:
        ee = _StateEE(pm, data)
    except StructureError:
        if pm.m.n_inputs == 1 and pm.m.n_outputs == 1:
            ee = _TransferEE(pm, data)
        else:
            raise

    names = list(pm.names)
    if start is None:
        th0 = np.zeros(len(names))
    else:
        s = start.params if hasattr(start, "params") else start
        th0 = np.array([float(dict(s).get(k, 0.0)) for k in names])
    delay_idx = [names.index(k) for k in pm.delay_free]
    lin_idx = [i for i in range(len(names)) if i not in delay_idx]
    if not lin_idx:
        affine = False
    elif isinstance(ee, _StateEE):
        # a model declared affine (every rig model) is so by construction
        affine = pm.m._declared_affine or pm.is_affine(th0)
    elif ee.affine is not None:
        affine = ee.affine                   # known from the structure (transfer function)
    else:
        affine = _is_affine(ee, th0, lin_idx)
    prob = mle.MLProblem(residuals=lambda ths: np.stack([ee(th)[0] for th in ths]),
                             jacobian=ee, names=names, lower=pm.lower, upper=pm.upper,
                             complex_residuals=True)
    if affine and not delay_idx:
        th, _ = _affine_solve(ee, th0, lin_idx, n_pass=3)
        v, dv = ee(th)
        s = mle.estimate_noise(v)
        M = cov = None
        bad = []
        if with_covariance:
            M = mle.information_matrix(dv, s, complex_residuals=True)
            cov, bad = mle.covariance(M, names, on_singular=on_singular)
        cost = mle.ml_cost(v, s)
        fit = mle.MLFit(theta=th, cov=cov, info=M, v=v, dv=dv, s=s, cost=cost,
                            cost_history=[mle.ml_cost(*_first(ee, th0)), cost],
                            iterations=1, converged=True,
                            reason="closed-form weighted least squares (linear in the parameters)",
                            unidentifiable=bad)
    else:
        if delay_idx and affine and delay_start == "grid":
            th0 = _delay_grid_start(ee.on, data, th0, lin_idx, delay_idx, pm, delay_grid_s,
                                    refine=refined_start, direct=getattr(ee, "grid_parts", None))
        elif delay_start not in ("grid", "zero"):
            raise EstimationError(f"delay_start must be 'grid' or 'zero', got {delay_start!r}")
        fit = mle.minimize_ml(prob, th0, tol=tol, max_iter=max_iter,
                                  on_singular=on_singular, warn=warn,
                                  with_covariance=with_covariance)
    if not refined_start:               # a starting value needs no measured transforms
        ee(fit.theta)
    return fit, ee




def _first(ee, th0):
    v, _ = ee(th0)
    return v, mle.estimate_noise(v)
