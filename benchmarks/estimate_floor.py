"""The floor of ``sid.estimate(m, "pitch")``: the same work in lean numpy/scipy, part by part.

Run:  ``python benchmarks/estimate_floor.py [--rounds 300]``

Issue 12 asks for ``sid.estimate(m, "pitch")`` on the loaded
``data/hawk/pitch_3211.csv`` in 2 ms.  This script writes the same
computation as lean as it can be written in numpy/scipy for exactly this
case (the rig's pitch model, Eq. 2: two states, one delayed input, two
outputs; the sidecar's rate- and position-limited servo), with everything
that depends only on the grid, the servo or the model's structure set up
once, outside the timing:

* ``servo``       — the servo's response to the held command, the same
  response as :func:`sidlib.actuator.deflection_arrays` (its coarse-grid
  collapse of the 10x fine grid, :func:`sidlib.actuator._held_response`) as
  two IIR filters (:func:`scipy.signal.lfilter`) and the same bound that no
  limit binds (:func:`sidlib.actuator._limits_clear`); the trim removed;
* ``transform``   — the end-corrected finite Fourier transform on the same
  band and grid: the plain sum by one real FFT of the zero-padded record (the
  0.02 Hz grid is on the FFT grid of 5000 samples at 100 Hz), the end
  corrections as one small product;
* ``start``       — fdoe's fdee start: the refined delay grid with the linear
  equation-error sub-problem (two weighted passes) at every grid point, from
  the grid points' Gram matrices (one (G, F) product), then
  Gauss-Newton on the equation-error ML cost;
* ``iterations``  — Gauss-Newton (Levenberg safeguard) on the frequency-domain
  output-error ML cost (Eq. 17, S_vv re-estimated), the same stopping rule as
  :func:`sidlib.mle.minimize_ml` (relative cost change, and the predicted
  change of the next step);
* ``covariances`` — the information matrix and its inverse (with the
  identifiability check's eigendecomposition), the white-noise kernel
  sandwich and the corrected block sandwich (CR3);
* ``result``      — the time response of the fitted model (modal first-order
  hold, :func:`scipy.signal.lfilter` per mode), R² and RMS per output, the
  correlation matrix.

Left out of the floor, on purpose: the checks of user input (columns,
units, finiteness, the band's input energy), the result object and its
tables, the warnings' bookkeeping.  They are part of the library's work
and of its overhead over the floor.

It checks that the floor reproduces ``sid.estimate``'s estimates, standard
errors (white-noise and corrected) and R² (prints the largest relative
differences; they must be below 1e-6), then times both in this process:
CPU time per call, medians over ``--rounds`` rounds, the library and the
floor interleaved, one BLAS thread.  The library's parts are its own
functions on the same inputs (``prepare_maneuver``, ``frequency_data``,
``equation_error_fit(refined_start=True)``, ``minimize_ml`` of
``_fdoe_problem``, ``frequency_covariances``; ``result`` is
``frequency_result`` minus ``frequency_covariances``).

A benchmark, not library code: written for this one record and model.
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"                    # one core: stable small-matrix timings

import argparse
import math
import pathlib
import time
import warnings

import numpy as np
import scipy.linalg
from scipy.signal import lfilter

import sidlib as sid
from sidlib import mle
from sidlib.estimation import common, equation_error, output_error

ROOT = pathlib.Path(__file__).resolve().parents[1]
CSV = ROOT / "data" / "hawk" / "pitch_3211.csv"
TOL = 1e-6
MAX_ITER = 50


# ----------------------------------------------------------------------------------- set-up
class Case:
    """Everything fixed by the record's grid, the servo and the model's structure."""

    def __init__(self, m):
        model = sid.models.pitch_model(m.airspeed_mps)
        pm = common.ParamMap(model, model.free_names)
        self.m, self.model, self.pm = m, model, pm
        self.names = list(pm.names)
        p = len(self.names)
        # the affine matrices, taken from sidlib's model once
        z = np.zeros(p)
        self.A0, self.B0, self.C, _ = (np.array(x) for x in pm.matrices(z))
        dA, dB, dC, dD = pm.jacobians(z)
        assert not np.any(dC) and not np.any(dD) and not np.any(pm.matrices(z)[3])
        self.dA, self.dB = np.array(dA), np.array(dB)          # (p, 2, 2), (p, 2, 1)
        self.idelay = self.names.index(pm.delay_free[0])
        self.lin = [i for i in range(p) if i != self.idelay]
        self.lower, self.upper = pm.lower.copy(), pm.upper.copy()
        # the record
        self.t = m.t.copy()
        self.cmd = m["eta_cmd"].copy()
        self.Zraw = np.array([m[k] for k in model.outputs])
        self.trim = common.trim_window(m, self.t)
        dt = float(self.t[1] - self.t[0])
        self.dt, N = dt, self.t.size
        self._servo(sid.actuator.Servo.from_metadata(m.meta["actuator"]), dt)
        # the transform: the plain sum by one real FFT of the zero-padded record (the
        # band's grid is on the FFT grid of 1/(df dt) samples), then the end corrections
        band = sid.transforms.default_band(N * dt, df_hz=0.02)
        ft = sid.transforms.FourierTransform(N, dt, band_hz=band, df_hz=0.02)
        W, d = ft.quadrature_weights
        th = ft.omega_rad_s * dt
        self.nfft = int(round(1.0 / (0.02 * dt)))
        self.bins = np.rint(ft.f_hz * self.nfft * dt).astype(int)
        assert np.allclose(2 * np.pi * self.bins / self.nfft, th, rtol=1e-12, atol=0)
        self.tw = dt * W                                                   # (F,)
        ends = np.zeros((8, ft.f_hz.size), complex)                        # first, last 4 samples
        ends[:4] = d.T
        ends[4:] = (np.exp(-1j * th * (N - 1))[:, None] * np.conj(d)).T    # x_{M-i}, i < 4
        self.tends = dt * ends
        self.iends = np.r_[0:4, N - 1 - np.arange(4)]
        self.f = ft.f_hz
        self.jw = 1j * ft.omega_rad_s
        self.T = N * dt
        # the noise kernel of the grid (the library caches it per grid too)
        fd = common.FrequencyData(ft.f_hz, np.zeros((1, ft.f_hz.size), complex),
                                  np.zeros((2, ft.f_hz.size), complex), self.T, 0.02,
                                  None, None, None, ft)
        self.K, self.L = fd.kernel
        self.n_indep = fd.n_independent
        self.block = max(int(2 * round(1.0 / max(self.T * 0.02, 1e-3))) + 1, 9)
        # the refined delay grid of fdoe's start
        lo = max(self.lower[self.idelay], 0.0)
        hi = min(self.upper[self.idelay], lo + 1.0)
        self.grid = np.arange(lo, hi + 1e-12, 0.25 / self.f[-1] / 4)
        self.E = np.exp(-np.outer(self.grid, self.jw))                     # (G, F)
        self.Cinv = np.linalg.inv(self.C)

    def _servo(self, servo, dt, k=10):
        """The servo's collapse onto the samples as constants (_held_response, ns = 1)."""
        A, B = servo._matrices()
        h = dt / k
        assert not servo.limited or h <= 1e-3 + 1e-12        # one sub-step per fine step
        # first-order hold over h: expm of the augmented matrix
        M = np.zeros((4, 4))
        M[:2, :2], M[:2, 2:3], M[2, 3] = A * h, B * h, 1.0
        E = scipy.linalg.expm(M)
        P, G1 = E[:2, :2], E[:2, 3]
        G0 = E[:2, 2] - G1
        ref = sid.models.discrete.discretise(A, B, h, "foh")
        assert all(np.allclose(x, y[:, 0] if y.ndim == 2 and y.shape[1] == 1 else y, rtol=1e-12,
                               atol=0) for x, y in zip((P, G0, G1), ref))
        g = G0 + G1
        powers = [np.eye(2)]
        sums = [np.zeros(2)]
        for i in range(k):
            sums.append(sums[-1] + powers[-1] @ g)
            powers.append(P @ powers[-1])
        powers, sums = np.array(powers), np.array(sums)
        PK, rho = powers[k], G1
        a = sums[k] - rho                   # x_{n+1} = Φ^K x_n + a c_n + ρ c_{n+1}
        p00, p01, p10, p11 = PK.ravel()
        self.sv_den = np.array([1.0, -(p00 + p11), p00 * p11 - p01 * p10])
        self.sv_num = [np.array([rho[0], a[0] - p11 * rho[0] + p01 * rho[1],
                                 -p11 * a[0] + p01 * a[1]]),
                       np.array([rho[1], p10 * rho[0] + a[1] - p00 * rho[1],
                                 p10 * a[0] - p00 * a[1]])]
        self.sv_last = powers[k - 1][0]     # row 0 of Φ^{K-1}
        self.sv_slast = sums[k - 1][0]
        self.sv_gain = servo.gain
        self.sv_xs = np.linalg.solve(np.eye(2) - P, g)
        self.sv_amax = np.abs(powers[:k] - np.eye(2)).max(axis=0)          # (2, 2)
        self.sv_step = np.abs(np.diff(powers[:, 0], axis=0)).max(axis=0)    # (2,)
        self.sv_G10 = abs(G1[0])
        self.sv_R = math.radians(servo.rate_limit_dps) if servo.rate_limit_dps else math.inf
        self.sv_L = (math.radians(servo.position_limit_deg) if servo.position_limit_deg
                     else math.inf)
        self.sv_h = h


# ----------------------------------------------------------------------------------- the floor
def servo_part(c):
    """Deflections (1, N) and outputs (2, N) about the trim."""
    cmd = c.cmd
    u = cmd - cmd[0]
    d0 = c.sv_gain * cmd[0]
    x0 = lfilter(c.sv_num[0], c.sv_den, u)
    x1 = lfilter(c.sv_num[1], c.sv_den, u)
    # the bound that no sub-step reaches a limit (_limits_clear)
    e0 = np.abs(x0 - u * c.sv_xs[0]).max()
    e1 = np.abs(x1 - u * c.sv_xs[1]).max()
    ax0 = abs(x0).max()
    ax1 = abs(x1).max()
    am = c.sv_amax
    dcm = np.abs(np.diff(u)).max()
    tol = 1e-9 * (max(ax0, ax1) + np.abs(u).max() * (1.0 + np.abs(c.sv_xs).max()) + abs(d0))
    pos = np.abs(x0 + d0).max() + am[0, 0] * e0 + am[0, 1] * e1
    rate = ax1 + am[1, 0] * e0 + am[1, 1] * e1
    step = c.sv_step[0] * e0 + c.sv_step[1] * e1 + c.sv_G10 * dcm
    if not (pos + tol < c.sv_L and rate + tol < c.sv_R and step + tol < c.sv_R * c.sv_h):
        raise RuntimeError("a limit may bind: not the case this floor is written for")
    last = c.sv_last[0] * x0 + c.sv_last[1] * x1 + c.sv_slast * u + d0
    defl = x0 + d0
    defl[1:] = 0.5 * (last[:-1] + defl[1:])
    w = c.trim
    U = (defl - defl[w].mean())[None]
    Z = c.Zraw - c.Zraw[:, w].mean(axis=1, keepdims=True)
    return U, Z


def transform_part(c, U, Z):
    x = np.vstack([U, Z])
    XY = c.tw * np.fft.rfft(x, c.nfft)[:, c.bins] + x[:, c.iends] @ c.tends
    return XY[:1], XY[1:]


def _solve_scaled(H, g):
    d = np.sqrt(H.diagonal())
    return np.linalg.solve(H / (d[:, None] * d), g / d) / d


def gauss_newton(c, ev, th):
    """minimize_ml's iteration (no parameter held: none is at a bound or insensitive here)."""
    v, dv = ev(th)
    N = v.shape[-1]
    p = th.size
    pw = np.sum(v.real ** 2 + v.imag ** 2, axis=-1)
    s = pw / N
    lam = 0.0
    it = 0
    for it in range(1, MAX_ITER + 1):
        w = 1.0 / s
        a = np.concatenate([dv, v[..., None]], axis=-1) * np.sqrt(w)[:, None, None]
        a = a.reshape(-1, p + 1)
        Mw = (a.conj().T @ a).real
        H, g = Mw[:p, :p], Mw[:p, p]
        q0 = pw @ w
        gn = None
        if lam == 0.0 and it > 1:
            gn = _solve_scaled(H, g)
            if 0.0 <= (g @ gn) / q0 < 0.5 * TOL:
                break
        while True:
            step = gn if (lam == 0.0 and gn is not None) else _solve_scaled(
                H + lam * np.diag(H.diagonal()), g)
            trial = np.minimum(np.maximum(th - step, c.lower), c.upper)
            vt, dvt = ev(trial)
            pwt = np.sum(vt.real ** 2 + vt.imag ** 2, axis=-1)
            qt = pwt @ w
            if qt <= q0:
                break
            lam = 1e-3 if lam == 0.0 else 10.0 * lam
            if lam > 1e8:
                raise RuntimeError("no step lowers the cost")
        rel = (q0 - qt) / q0
        th, v, dv, pw = trial, vt, dvt, pwt
        s = pw / N
        lam = 0.0 if lam < 1e-4 else lam / 10.0
        if rel < TOL:
            break
    return th, v, dv, s, it


def start_part(c, Uf, Zf):
    """fdoe's fdee start: refined delay grid + linear sub-problem, then Gauss-Newton."""
    jw, lin, F = c.jw, c.lin, Zf.shape[-1]
    X = c.Cinv @ Zf                                                     # states from outputs
    dAX = np.matmul(c.dA, X)                                            # (p, 2, F)
    q = len(lin)
    # [J_lin | v] of the output part and of the input part at zero delay, (2, F, q + 1)
    P = np.empty((2, F, q + 1), complex)
    Q = np.empty((2, F, q + 1), complex)
    P[..., :q] = -dAX[lin].transpose(1, 2, 0)
    P[..., q] = jw * X - c.A0 @ X
    Q[..., :q] = -(c.dB[lin] @ Uf).transpose(1, 2, 0)
    Q[..., q] = -(c.B0 @ Uf)
    # Gram matrices of [J | v] at every grid point, a = P + Q e^{-jωτ}: per output
    # Re Σ_f a^H a = C0 + X + Xᵀ with X = Re Σ_f e^{-jωτ} P̄ Qᵀ, one (G, F) product
    C0 = (np.matmul(P.conj().transpose(0, 2, 1), P)
          + np.matmul(Q.conj().transpose(0, 2, 1), Q)).real                # (2, q+1, q+1)
    O = (P.conj()[..., :, None] * Q[..., None, :]).transpose(1, 0, 2, 3).reshape(F, -1)
    Xg = (c.E @ O).real.reshape(c.E.shape[0], 2, q + 1, q + 1)
    Mg = C0[None] + Xg + Xg.transpose(0, 1, 3, 2)                          # (G, 2, q+1, q+1)
    JJ, Jv, vv = Mg[..., :q, :q], Mg[..., :q, q], Mg[..., q, q]
    s = vv / F
    for _ in range(2):
        w = 1.0 / s
        H = np.einsum("gr,grpq->gpq", w, JJ)
        g = np.einsum("gr,grp->gp", w, Jv)
        dg = np.sqrt(np.einsum("gpp->gp", H))
        delta = -np.linalg.solve(H / (dg[:, :, None] * dg[:, None, :]),
                                 (g / dg)[..., None])[..., 0] / dg
        power = (vv + 2.0 * np.einsum("grp,gp->gr", Jv, delta)
                 + np.einsum("gp,grpq,gq->gr", delta, JJ, delta))
        s = power / F
    k = int(np.argmin(np.log(s).sum(axis=-1)))
    th = np.zeros(len(c.names))
    th[lin] = delta[k]
    th[c.idelay] = c.grid[k]
    zdot = jw * X
    idl = c.idelay

    def ev(th):
        A = c.A0 + np.tensordot(th, c.dA, 1)
        B = c.B0 + np.tensordot(th, c.dB, 1)
        Ue = Uf * np.exp(-jw * th[idl])
        v = zdot - A @ X - B @ Ue
        dv = -(dAX + c.dB @ Ue)
        dv[idl] -= B @ (-jw * Ue)
        return v, dv.transpose(1, 2, 0)

    return gauss_newton(c, ev, th)[0]


def iterations_part(c, Uf, Zf, th):
    jw, idl = c.jw, c.idelay
    C = c.C

    def ev(th):
        A = c.A0 + np.tensordot(th, c.dA, 1)
        B = c.B0 + np.tensordot(th, c.dB, 1)
        Ue = Uf[0] * np.exp(-jw * th[idl])
        m00, m11 = jw - A[0, 0], jw - A[1, 1]
        r = 1.0 / (m00 * m11 - A[0, 1] * A[1, 0])
        R = np.array([[m11 * r, A[0, 1] * r], [A[1, 0] * r, m00 * r]])   # (2, 2, F)
        BU = B[:, 0, None] * Ue                                           # (2, F)
        Xs = (R * BU[None]).sum(axis=1)                                   # (2, F)
        rhs = np.matmul(c.dA, Xs) + c.dB[:, :, 0, None] * Ue              # (p, 2, F)
        rhs[idl] += B[:, 0, None] * (-jw * Ue)
        dX = (R[None] * rhs[:, None]).sum(axis=2)                         # (p, 2, F)
        return Zf - C @ Xs, -np.matmul(C, dX).transpose(1, 2, 0)

    return gauss_newton(c, ev, th)


def covariances_part(c, v, dv, s):
    p = dv.shape[-1]
    a = (dv / np.sqrt(s)[:, None, None]).reshape(-1, p)
    M = 2.0 * (a.conj().T @ a).real
    d = np.sqrt(M.diagonal())
    w, V = np.linalg.eigh(M / np.outer(d, d))
    if not w[0] > 1e-12 * w[-1]:
        raise RuntimeError("unidentifiable")
    cov = ((V / w) @ V.T) / np.outer(d, d)
    # white noise: the kernel sandwich (Hm = D S^-1 G = G / sqrt(s))
    Hm = dv / np.sqrt(s)[:, None, None]
    Hh = Hm.conj().reshape(-1, p).T
    mid = (Hh @ (c.K @ Hm).reshape(-1, p)).real + (Hh @ (c.L @ Hm.conj()).reshape(-1, p)).real
    n_real = 2.0 * v.shape[0] * c.n_indep
    cov_w = (n_real / (n_real - p)) * 2.0 * cov @ (0.5 * (mid + mid.T)) @ cov
    # corrected: cluster-robust over blocks of frequencies, each divided by I - H_bb
    # (by the push-through identity: an n_p x n_p system per block)
    F = v.shape[-1]
    nb = -(-F // c.block)
    qb, extra = divmod(F, nb)
    Ainv = 2.0 * cov
    wv = 1.0 / s
    scores = []
    for start, size, count in ((0, qb + 1, extra), (extra * (qb + 1), qb, nb - extra)):
        if count == 0:
            continue
        stop = start + size * count
        gb = dv[:, start:stop].reshape(2, count, size, p).transpose(1, 0, 2, 3)
        gb = gb.reshape(count, 2 * size, p)
        xb = v[:, start:stop].reshape(2, count, size).transpose(1, 0, 2).reshape(count, -1)
        g = np.concatenate([gb.real, gb.imag], axis=1)
        x = np.concatenate([xb.real, xb.imag], axis=1)
        gw = g * np.tile(np.repeat(wv, size), 2)[:, None]
        gwT = gw.transpose(0, 2, 1)
        Mb = np.eye(p) - (gwT @ g) @ Ainv
        scores.append(np.linalg.solve(Mb, gwT @ x[..., None])[..., 0])
    score = np.concatenate(scores)
    cov_c = Ainv @ (score.T @ score) @ Ainv
    return cov_w, 0.5 * (cov_c + cov_c.T)


def result_part(c, th, U, Z, cov):
    A = c.A0 + np.tensordot(th, c.dA, 1)
    B = c.B0 + np.tensordot(th, c.dB, 1)
    t, h = c.t, c.dt
    u = np.interp(t - th[c.idelay], t, U[0])
    lam, V = np.linalg.eig(A)
    b = np.linalg.solve(V, B[:, 0])
    CV = c.C @ V
    Y = np.zeros((2, t.size))
    for i in range(lam.size):
        if lam[i].imag < 0:
            continue
        lh = lam[i] * h
        e = np.exp(lh)
        p1 = (e - 1.0) / lh
        p2 = (e - 1.0 - lh) / lh ** 2
        f = (h * (p1 - p2) * b[i]) * u
        f[:-1] += (h * p2 * b[i]) * u[1:]
        zi = lfilter([0.0, 1.0], [1.0, -e], f)
        k = 2.0 if lam[i].imag > 0 else 1.0
        Y += k * (CV[:, i, None] * zi).real
    r = Z - Y
    ss = np.sum(r * r, axis=1)
    zc = Z - Z.mean(axis=1, keepdims=True)
    r2 = 1.0 - ss / np.sum(zc * zc, axis=1)
    rms = np.sqrt(ss / t.size)
    se = np.sqrt(cov.diagonal())
    corr = cov / np.outer(se, se)
    return Y, r2, rms, se, corr


def floor(c, *, parts=False):
    """The whole computation: (estimates, s.e., corrected s.e., R², iterations).

    ``parts=True``: also every intermediate, by name (for timing the parts).
    """
    U, Z = servo_part(c)
    Uf, Zf = transform_part(c, U, Z)
    th0 = start_part(c, Uf, Zf)
    th, v, dv, s, it = iterations_part(c, Uf, Zf, th0)
    cov_w, cov_c = covariances_part(c, v, dv, s)
    _, r2, rms, se, _ = result_part(c, th, U, Z, cov_w)
    out = th, se, np.sqrt(cov_c.diagonal()), r2, it
    return (out, dict(U=U, Z=Z, Uf=Uf, Zf=Zf, th0=th0, th=th, v=v, dv=dv, s=s,
                      cov_w=cov_w)) if parts else out


# ----------------------------------------------------------------------------------- timing
def lib_jobs(c):
    """The library's parts on the same inputs (its own functions)."""
    m, model, pm = c.m, c.model, c.pm
    t, U, Z = common.prepare_maneuver(m, model)
    d = common.frequency_data(t, U, Z, model)

    def start():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return equation_error.equation_error_fit(pm, d, on_singular="warn", warn=False,
                                                     with_covariance=False, refined_start=True)

    th0 = pm.start(dict(zip(pm.names, start()[0].theta)))

    def iterations():
        jac, res = output_error._fdoe_problem(pm, d, False)
        prob = mle.MLProblem(residuals=res, jacobian=jac, names=list(pm.names), lower=pm.lower,
                             upper=pm.upper, complex_residuals=True)
        return mle.minimize_ml(prob, th0)

    fit = iterations()
    return {
        "servo": lambda: common.prepare_maneuver(m, model),
        "transform": lambda: common.frequency_data(t, U, Z, model),
        "start": start,
        "iterations": iterations,
        "covariances": lambda: common.frequency_covariances(fit, d),
        "result+cov": lambda: common.frequency_result(
            fit, list(pm.names), pm, d, model, method="fdoe", name="", model_name=None,
            reference=None, time_response=True, n_model=len(pm.names)),
        "total": lambda: sid.estimate(m, "pitch"),
    }


def floor_jobs(c):
    x = floor(c, parts=True)[1]
    U, Z, Uf, Zf, th0, th = (x[k] for k in ("U", "Z", "Uf", "Zf", "th0", "th"))
    v, dv, s, cov_w = x["v"], x["dv"], x["s"], x["cov_w"]
    return {
        "servo": lambda: servo_part(c),
        "transform": lambda: transform_part(c, U, Z),
        "start": lambda: start_part(c, Uf, Zf),
        "iterations": lambda: iterations_part(c, Uf, Zf, th0),
        "covariances": lambda: covariances_part(c, v, dv, s),
        "result+cov": lambda: (covariances_part(c, v, dv, s), result_part(c, th, U, Z, cov_w)),
        "total": lambda: floor(c),
    }


def check(c):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = sid.estimate(c.m, "pitch")
    th, se, se_c, r2, it = floor(c)

    def rel(a, b):
        a, b = np.asarray(a, float), np.asarray(b, float)
        return float(np.max(np.abs(a - b) / np.abs(b)))

    lib_r2 = [res.info["fit"][k]["r_squared"] for k in c.model.outputs]
    diffs = {"estimates": rel(th, res.params[c.names].to_numpy()),
             "std_errors": rel(se, res.std_errors[c.names].to_numpy()),
             "std_errors_corrected": rel(se_c, res.std_errors_corrected[c.names].to_numpy()),
             "R^2": rel(r2, lib_r2)}
    print(f"floor against sid.estimate (iterations {it} / {res.iterations}); "
          "largest relative differences:")
    for k, x in diffs.items():
        print(f"  {k:<22}{x:.1e}")
    ok = max(diffs.values()) < 1e-6 and it == res.iterations
    print("  the same work (all below 1e-6)" if ok else "  NOT the same work")
    return ok


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=300)
    a = ap.parse_args()
    warnings.simplefilter("ignore")
    c = Case(sid.read_maneuver(CSV))
    if not check(c):
        raise SystemExit(1)
    jobs = {"library": lib_jobs(c), "floor": floor_jobs(c)}
    parts = list(jobs["floor"])
    times = {k: {p: [] for p in parts} for k in jobs}
    for _ in range(5):                      # warm-up
        for k in jobs:
            for p in parts:
                jobs[k][p]()
    for _ in range(a.rounds):               # interleaved: the same load on both
        for p in parts:
            for k in jobs:
                t0 = time.process_time()
                jobs[k][p]()
                times[k][p].append(time.process_time() - t0)
    med = {k: {p: 1e3 * float(np.median(v)) for p, v in times[k].items()} for k in jobs}
    for k in jobs:
        med[k]["result"] = med[k]["result+cov"] - med[k]["covariances"]
        med[k]["sum of parts"] = sum(med[k][p] for p in parts[:5]) + med[k]["result"]
    print(f"\nCPU time per call, medians of {a.rounds} interleaved rounds, one BLAS thread; "
          f"load average {os.getloadavg()[0]:.2f}")
    print(f"{'part':<14}{'library [ms]':>14}{'floor [ms]':>12}{'ratio':>8}")
    for p in ("servo", "transform", "start", "iterations", "covariances", "result",
              "sum of parts", "total"):
        lb, fl = med["library"][p], med["floor"][p]
        print(f"{p:<14}{lb:>14.3f}{fl:>12.3f}{lb / fl:>8.2f}")
    print(f"glue (library total - its parts): "
          f"{med['library']['total'] - med['library']['sum of parts']:.3f} ms")


if __name__ == "__main__":
    main()
