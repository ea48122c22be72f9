"""Frequency-domain output error with per-input time delays (Eqs. 14–17, 20–23).

The measured outputs and the inputs are transformed to the frequency domain
on a band (finite Fourier transform, :mod:`sidlib.transforms`); the
model output is

    ỹ(ω_k) = [C (jω_k I − A)⁻¹ B + D] ũ(ω_k) e^{−jω_k τ}          (Eqs. 14–15)

and the residuals ṽ = z̃ − ỹ (Eq. 20) are minimised in the ML sense (Eq. 17)
by the modified Newton–Raphson core with S_vv from Eq. 21.  Everything is
vectorised over frequency: one batched :func:`numpy.linalg.solve` on the
``(n_freq, n, n)`` stack ``jωI − A`` gives the response and, with the
analytic sensitivities

    ∂ỹ/∂θ = C R (∂A/∂θ x̃ + ∂B/∂θ ũe) + ∂C/∂θ x̃ + ∂D/∂θ ũe,   R = (jωI − A)⁻¹
    ∂ỹ/∂τ_i = −jω [C R B + D]_{:, i} ũ_i e^{−jωτ_i},

all parameter derivatives in the same solve.  Starting values default to
the frequency-domain equation-error estimates (:func:`fdee`), as in the
paper.

Record requirements
-------------------
The model ``ỹ = H(jω) ũ`` has no initial- or final-condition term, so it
holds for records that start and end in steady state (the finite Fourier
transform of ẋ then equals jω x̃).  The rig maneuvers do: the input starts
after a second of trim and the response has died out well before the end
of the 12 s record, and :func:`sidlib.estimation.estimate` removes the trim
values first.  For records that end in motion, pass ``boundary=True`` to
estimate the initial and final states as nuisance parameters
(``ỹ += C R (x(0) − x(T) e^{−jωT})``).

Standard errors
---------------
The estimates are those of Eq. 17 (one S_vv per output, every frequency
weighted alike, as in the paper and SIDPAC's ``fdoe``); only how their
covariance is computed accounts for the grid.  On a grid finer than the
natural resolution 1/T (0.02 Hz against 1/T = 0.083 Hz for a 12 s
record) neighbouring frequencies of transformed white noise are
correlated: ``E[X_k X_l*] = σ² dt² Σ_n w_kn conj(w_ln)``, a Dirichlet
kernel K with the transform's end-correction weights
(:func:`sidlib.estimation.common.noise_kernel`, exact, O(F²) once per
grid).  ``std_errors`` is the covariance of the estimator under white
measurement noise with residual covariance ``s_o K`` per output, the
sandwich ``A⁻¹ [½ Re Σ_o (G^H W K W G + G^H W L W Ḡ)] A⁻¹``, ``A = Re Σ
G^H W G``, ``W = S⁻¹`` (:func:`sidlib.mle.kernel_residual_covariance`),
with S_vv corrected for the n_p degrees of freedom of the fit.  The
complementary kernel ``L = E[X_k X_l]`` is included; on the default band
(from 2/T) it is below 0.08 and changes the standard errors by less than
1e-4 relative (it grows only for bands reaching 0 Hz or Nyquist).  This
replaces the earlier scaling of the information by κ = min(1, T·Δf), a
factor that is right only on average over the band.

Why a sandwich and not generalised least squares with ``K⁻¹`` weighting
(the efficient estimator, Pintelon & Schoukens 2012, ch. 7 and 9): on an
oversampled grid K has numerical rank ≈ T·(f1 − f0), a quarter of F at
0.02 Hz and 12 s, so ``K⁻¹`` needs a truncation, and it would change the
estimates the paper and SIDPAC define; the sandwich keeps them and is exact
(Monte Carlo, pitch model, 3-2-1-1, 2400 seeds: scatter/s.e. 0.99–1.02 for
10 s records and 0.99–1.01 for 30 s; ``tests/test_estimation_montecarlo.py``
checks [0.9, 1.1] with 400 seeds).

The delay ``tau_eta`` (issue 13): with 150 seeds its scatter/s.e. had come
out at 1.04–1.16 over several seed sets; with 2400 seeds it is 0.997 (10 s)
and 0.991 (30 s), and 150-seed sets of the same estimator range from 0.92
to 1.12 for tau and 0.87 to 1.23 for other parameters — sampling scatter,
not a wrong bound.  Separately measured (2400 seeds): the estimator scatters
1.3 % (10 s) and 0.4 % (30 s) more than its linearisation about the truth
(the nonlinearity of ``e^{-jωτ}`` and of the damping), and the bound
evaluated at the estimate is 1.1 % (10 s) smaller than the exact one at the
truth; both are finite-sample effects of order 1/T, too small to correct.

Coloured residuals: ``std_errors_corrected``
--------------------------------------------
``std_errors_corrected`` is a cluster-robust sandwich over frequency blocks
with the jackknife correction (:func:`sidlib.mle.block_residual_covariance`,
CR3 of Bell & McCaffrey 2002): the band is cut into blocks of two natural
resolutions 1/T (at least 9 frequencies), every output of a block together,
and each block's residuals ``x_b`` enter the meat as ``(I − H_bb)⁻¹ x_b``,
``H_bb`` the block of the fit's hat matrix.  No model of the residual
spectrum is needed: within a block the residuals' own outer product carries
any spectrum and any coupling between outputs (one gust drives θ and q
coherently, and ``V_T`` is identified from the kinematic link between them)
and between neighbouring frequencies; correlation between blocks is
neglected.

Why the hat-matrix factor.  The exact covariance of the residuals at the
truth (known in a simulation: the gust's response through the model and
the transform matrix) gives a sandwich that matches the scatter of the
linearised estimator (yaw, 100 seeds: 0.92–1.05).  Sandwiches built from
the *fitted* residuals came out 12–30 % below it, because at the resonance
the fitted residuals keep only 40–60 % of the disturbance's power (the
damping and frequency parameters move to follow the gust there) while
above it they hold up to 1.8 times too much; smoothing cannot restore
that, the hat-matrix block does.

Turbulence: what was tried, and the evidence
--------------------------------------------
Monte Carlo, pitch, yaw and roll models, first-order gusts (0.5 s) entering
like the wind-axis velocity, 12 s records, 100 seeds; mean corrected s.e. /
scatter (1 is honest; ``tests/test_estimation_montecarlo.py`` guards the
last row with 60 seeds):

=====================================  ===========  ===========  ===========
corrected bound                        pitch        yaw          roll
=====================================  ===========  ===========  ===========
plain bounds (white-noise sandwich)    0.48–2.07    0.29–2.16    0.45–0.70
per-output smoothed power              0.63–2.47    0.49–3.11    0.64–0.74
same, ``boundary=True`` (leakage)      0.63–2.46    0.47–3.07    0.59–0.65
smoothed cross-spectrum                0.72–0.87    0.56–0.86    not run
cross-spectrum + leverage              0.76–1.01    0.64–0.86    0.74–1.05
same + absorption from the hat matrix  not run      0.70–0.93    not run
block jackknife, blocks of 5           0.81–1.00    0.74–0.99    0.79–0.98
block jackknife, 9 (used)              0.93–1.19    0.88–1.25    0.91–1.08
block jackknife, 17                    1.05–1.39    1.07–1.38    0.99–1.21
=====================================  ===========  ===========  ===========

(The "used" row spans two independent 100-seed sets.)  White-noise records
with the block jackknife: 0.98–1.02 (10 s, 11 frequencies per block) and
0.96–1.03 (30 s, 9); with 5 frequencies per block 30 s records came out at
0.86–0.91, hence the floor of 9.

1. Boundary terms change nothing: the leakage of unfinished gust
   responses is not what made the bounds wrong.
2. Treating the outputs as independent put ``V_T``'s bound at 2.5–3.1
   times the scatter; the cross-spectrum fixed that, but every sandwich
   built from smoothed fitted residuals stayed optimistic for the damping
   derivatives (yaw ``n_r`` 0.64) for the absorption described above.
3. A time-domain-equivalent sandwich (Morelli–Klein on the simulated-output
   residuals) reached 0.80–1.07 for pitch but 0.62–1.09 for yaw and 1.6–2.8
   for roll, whose roll angle integrates the gust; not used.
4. Iterated frequency-dependent weighting (ML with the estimated residual
   cross-spectrum, Pintelon & Schoukens 2012, ch. 9), measured on yaw with
   100 seeds: it changes the estimates, and for the better (scatter of
   ``V_T`` and ``tau_zeta`` 0.23–0.31 of plain fdoe's, ``n_zeta`` 0.5–0.6,
   ``n_v``, ``n_r`` 0.74–0.89), but its own bounds were 0.34–0.57 of its
   scatter with the spectrum smoothed over 9 frequencies (weights 1/P̂ from
   a spectrum with a few degrees of freedom overstate the information) and
   0.66–1.05 over 25–81.  Not offered yet: it needs a smoother (parametric)
   spectrum and its own bound.
5. The estimator itself is nonlinear under gusts: yaw's ``n_v`` and
   ``tau_zeta`` scatter 14–18 % more than the linearised estimator (roll's
   ``l_p`` 12 %), so no first-order bound can be exact there.

For turbulent records the filter-error method models the disturbance, but
only when its model matches it (see :mod:`sidlib.estimation.filter_error`).

References
----------
Bell, R. M. and McCaffrey, D. F., Survey Methodology 28(2), 2002 (CR2/CR3
cluster-robust covariances); Klein & Morelli, *Aircraft System
Identification*, AIAA, 2006, ch. 7;
Morelli, E. A., "Frequency domain system identification", SIDPAC ``fdoe``;
Pintelon, R. and Schoukens, J., *System Identification: A Frequency Domain
Approach*, 2nd ed., Wiley/IEEE, 2012, sec. 2.2 (leakage, covariance of the
DFT of noise) and ch. 9 (covariance of the estimates).
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np

from .. import mle
from .._threads import single_blas_thread
from ..exceptions import EstimationError
from .common import (INTERSAMPLE_RULE, ParamMap, end_phase, frequency_data, frequency_result,
                     input_rule_change, warn_if_end_terms_matter, warn_if_intersample_matters,
                     warn_unless_at_rest)
from .equation_error import StructureError, equation_error_fit

__all__ = ["fdoe"]


def _resolvent(jw, A):
    """``R = (jω_f I − A)⁻¹`` for every frequency, laid out (n, n, F).

    For one or two states the inverse in closed form (the adjugate over the
    determinant: a few array operations over all frequencies, where numpy's
    batched ``inv`` makes one LAPACK call per frequency, ~1.5 µs a 2x2
    matrix, more than the arithmetic); else :func:`numpy.linalg.inv`.

    Parameters
    ----------
    jw : complex ndarray (F,), rad/s
        ``j ω`` of the grid.
    A : ndarray (n, n)
        State matrix.

    Returns
    -------
    complex ndarray (n, n, F)
    """
    n = A.shape[0]
    if n == 1:
        return (1.0 / (jw - A[0, 0]))[None, None, :]
    if n == 2:
        m00, m11 = jw - A[0, 0], jw - A[1, 1]
        r = 1.0 / (m00 * m11 - A[0, 1] * A[1, 0])
        return np.array([[m11 * r, A[0, 1] * r], [A[1, 0] * r, m00 * r]])
    return np.linalg.inv(jw[:, None, None] * np.eye(n) - A).transpose(1, 2, 0)


class _FreqResponse:
    """ỹ(θ) = (C R B + D) ũ e^{-jωτ} and its analytic sensitivities.

    Two evaluations, the same numbers to rounding (tests/test_fast_paths.py):

    * a transfer-function model (:meth:`LinearModel._transfer_polynomials`):
      ``H = n(jω)/d(jω)`` from the coefficients directly, ``∂H/∂θ = (∂n −
      H ∂d)/d`` with constant ``∂n, ∂d``;
    * any other model: the resolvent ``R = (jωI − A)⁻¹`` (:func:`_resolvent`)
      and all sensitivities through it at once.
    """

    def __init__(self, pm, fd, *, structure=True):
        self.pm, self.fd = pm, fd
        self.jw = 1j * fd.omega_rad_s
        n = pm.m.n_states
        self.eye = np.eye(n)
        tf = pm.m._transfer_polynomials() if structure else None
        self.tf = tf is not None
        if self.tf:
            base, S = tf
            P = self.jw[:, None] ** np.arange(n, -1, -1)                  # (F, n+1)
            self._Pbase = P @ base.T                                      # (F, 2): d, n
            self._PS = np.matmul(P, S)                                    # (2, F, p)
            self._delay_jac = pm.delay_jac[:, 0]

    def _structure(self, D, dC, dD):
        """``(any dC, any D or dD)``, kept while the Jacobians are the same (constant) arrays.

        A declared-affine model hands out the same ``dC``, ``dD`` every call;
        with ``dD`` constant, ``D`` is constant too where ``dD`` is zero.
        """
        c = getattr(self, "_struct", None)
        if c is None or c[0] is not dC or c[1] is not dD:
            c = self._struct = (dC, dD, bool(np.any(dC)), bool(np.any(dD) or np.any(D)))
        return c[2], c[3]

    def _polynomial(self, th, jac):
        fd = self.fd
        tau = self.pm.delays(th)
        Ue = fd.U[0] * np.exp(-self.jw * tau[0]) if tau[0] else fd.U[0]
        PS = self._PS
        dval = self._Pbase[:, 0] + PS[0] @ th
        nval = self._Pbase[:, 1] + PS[1] @ th
        H = nval / dval
        Y = H * Ue
        if not jac:
            return Y[None], None
        dY = ((PS[1] - H[:, None] * PS[0]) * (Ue / dval)[:, None]
              - (self.jw * Y)[:, None] * self._delay_jac)
        return Y[None], dY[None]

    def __call__(self, th, jac=True):
        if self.tf:
            return self._polynomial(th, jac)
        pm, fd, jw = self.pm, self.fd, self.jw
        A, B, C, D = pm.matrices(th)
        tau = pm.delays(th)
        phase = np.exp(-np.outer(tau, jw)) if np.any(tau) else None
        Ue = fd.U * phase if phase is not None else fd.U          # (m, F)
        R = _resolvent(jw, A)                                     # (n, n, F)
        # for the end-term and intersample checks at the estimate
        self.last = (th.tobytes(), C, R, B, D, phase)
        # products with R frequency by frequency as broadcast sums over the
        # (few) states: no batched matmul of tiny matrices
        X = (R * (B @ Ue)[None]).sum(axis=1)                      # (n, F)
        Y = C @ X + D @ Ue                                        # (r, F)
        if not jac:
            return Y, None
        dA, dB, dC, dD = pm.jacobians(th)
        # right-hand sides dA x + dB ue + B due, all parameters at once
        rhs = np.matmul(dA, X) + np.matmul(dB, Ue)                # (p, n, F)
        if pm.delay_free:
            dUe = pm.delay_jac[:, :, None] * (-jw * Ue)[None]     # (p, m, F)
            rhs = rhs + np.matmul(B, dUe)
        dX = (R[None] * rhs[:, None]).sum(axis=2)                 # (p, n, F)
        dY = np.matmul(C, dX)                                     # (p, r, F)
        c_free, d_term = self._structure(D, dC, dD)
        if c_free:
            dY = dY + np.matmul(dC, X)
        if d_term:
            dY = dY + np.matmul(dD, Ue)
            if pm.delay_free:
                dY = dY + np.matmul(D, dUe)
        # parameters last and contiguous: the BLAS products downstream need it
        return Y, np.ascontiguousarray(dY.transpose(1, 2, 0))


class _Boundary:
    """Initial/final-state nuisance term C R (x0 − xT e^{−jωT}) (linear in x0, xT)."""

    def __init__(self, fd, n):
        self.e = end_phase(fd)           # the last sample's time, (N - 1) dt
        self.n = n

    def __call__(self, C, A, jw, xb):
        n = self.n
        Mk = jw[:, None, None] * np.eye(n) - A
        Rinv_cols = np.linalg.solve(Mk, np.broadcast_to(np.eye(n), (jw.size, n, n)))  # R
        CR = np.einsum("ij,fjk->fik", C, Rinv_cols)               # (F, r, n)
        G = np.concatenate([CR, -CR * self.e[:, None, None]], axis=2)   # (F, r, 2n)
        return np.einsum("fik,k->if", G, xb), np.moveaxis(G, 0, 1)     # (r,F), (r,F,2n)


def _end_sensitivity(pm, fd, th, resp=None):
    """The residuals' sensitivity to the end state, ``C R(ω) e^{-jωT}``: (n, n_out, F).

    ``C`` and ``R`` from ``resp``'s last evaluation when it was at ``th``.
    """
    last = getattr(resp, "last", None)
    if last is not None and last[0] == np.asarray(th, float).tobytes():
        C, R = last[1], last[2]
    else:
        A, _, C, _ = pm.matrices(th)
        R = _resolvent(1j * fd.omega_rad_s, A)
    n, F = R.shape[1], R.shape[2]
    CR = (C @ R.reshape(n, n * F)).reshape(C.shape[0], n, F)       # (n_out, n, F)
    G = np.empty((n, C.shape[0], F), complex)
    np.multiply(CR.transpose(1, 0, 2), end_phase(fd), out=G)
    return G


def _output_change(resp, th, fd, known, Y=None):
    """The residuals' change, ``−H(jω) δũ e^{-jωτ}`` at ``th``, for the input read linear
    between samples (:func:`~sidlib.estimation.common.input_rule_change`), or None.

    With ``Y``, the model's output at ``th`` (``Z − v`` of a fit without
    boundary terms), and no input left out: ``δũ = r ũ + c``
    (:meth:`~sidlib.transforms.FourierTransform.rule_change_parts`), so the
    change is ``−(r Y + H c e^{-jωτ})``, and ``c`` (the record's first and
    last samples only) goes through the response the fit's last evaluation
    left (:func:`_response_to`).  Otherwise the response is evaluated on
    ``δũ``.
    """
    ft = fd.transform
    if Y is not None and ft is not None and fd.u is not None and not (known and any(known)) \
            and ft.end_correction != INTERSAMPLE_RULE:
        r, c = ft.rule_change_parts(fd.u, INTERSAMPLE_RULE)
        dY = r * Y
        if np.any(c):
            dY = dY + _response_to(resp, th, c)
        return -dY
    dU = input_rule_change(fd, known)
    if dU is None:
        return None
    return -_response_to(resp, th, dU)


def _response_to(resp, th, U):
    """``H(jω) U e^{-jωτ}`` at ``th`` for input transforms ``U`` (m, F): (r, F).

    From ``resp``'s last evaluation when it was at ``th`` (a transfer
    function's polynomials, or the state-space model's resolvent), else by
    evaluating ``resp`` on ``U``.
    """
    pm, jw = resp.pm, resp.jw
    last = getattr(resp, "last", None)
    if resp.tf:                         # (its Ue as in _polynomial)
        tau = pm.delays(th)
        Ue = U[0] * np.exp(-jw * tau[0]) if tau[0] else U[0]
        H = (resp._Pbase[:, 1] + resp._PS[1] @ th) / (resp._Pbase[:, 0] + resp._PS[0] @ th)
        return (H * Ue)[None]
    if last is not None and len(last) == 6 and last[0] == np.asarray(th, float).tobytes():
        _, C, R, B, D, phase = last
        Ue = U * phase if phase is not None else U
        X = (R * (B @ Ue)[None]).sum(axis=1)
        return C @ X + D @ Ue
    other = object.__new__(type(resp))
    other.__dict__.update(resp.__dict__)
    other.fd = dataclasses.replace(resp.fd, U=U)
    return other(th, jac=False)[0]


def _fdoe_problem(pm, fd, boundary):
    resp = _FreqResponse(pm, fd)
    n_p = len(pm.names)
    bnd = _Boundary(fd, pm.m.n_states) if boundary else None

    def jacobian(th):
        Y, dY = resp(th[:n_p])
        if bnd is not None:
            A, _, C, _ = pm.matrices(th[:n_p])
            Yb, G = bnd(C, A, resp.jw, th[n_p:])
            Y = Y + Yb
            dY = np.concatenate([dY, G], axis=2)
        return fd.Z - Y, -dY

    def residuals(thetas):
        return np.stack([jacobian(th)[0] for th in thetas])

    jacobian.resp = resp
    return jacobian, residuals


@single_blas_thread
def fdoe(t_s=None, u=None, z=None, model=None, *, data=None, band_hz=None, df_hz=0.02,
         start=None, free=None, boundary=False, tol=1e-6, max_iter=50, on_singular="raise",
         name="", model_name=None, reference=None, time_response=True, warn=True,
         servo_inputs=None):
    """Frequency-domain output-error estimation (Eqs. 14–17, 20–23).

    Parameters
    ----------
    t_s : array_like (N,), s
        Uniform sample times (or give ``data``).
    u : array_like (n_inputs, N), DataFrame or dict
        Inputs, SI (rad for surfaces), before the delays.
    z : array_like (n_outputs, N), DataFrame or dict
        Measured outputs, SI.
    model : sidlib.models.LinearModel
        Any parameterised linear model with per-input delays.
    data : FrequencyData, optional
        An already transformed record (then ``t_s, u, z`` are not needed).
    band_hz : (float, float), Hz, optional
        Band; default ``(2/T, 3 Hz)``.
    df_hz : float, Hz
        Resolution.
    start : mapping, EstimationResult or str, optional
        Starting values; default the :func:`fdee` estimates, their Newton
        iterations started from a refined delay grid and the linear
        sub-problem's solution there (fewer iterations to the same
        minimum; see :func:`~sidlib.estimation.equation_error.equation_error_fit`).
        ``"fdee"``: the fdee estimates from zeros as :func:`fdee` computes
        them (the same minimum to within its ``tol``).  Pass ``"nominal"``
        to start from the model's nominal values.  When equation error does
        not apply to the model (states not reconstructible from the outputs:
        a parameter in C, C not square, and not single-input single-output)
        the default starts from the nominal values, and ``info["start"]``
        says so and why; ``"fdee"`` then raises.
    free : list of str, optional
        Parameters to estimate (default the model's free ones).
    boundary : bool
        Also estimate initial and final states (nuisance ``x0_*``, ``xT_*``).
    tol : float
        Relative cost change for convergence.
    max_iter : int
        Iteration limit.
    on_singular : {"raise", "warn"}
        Singular information matrix handling.
    name : str
        Record name for the result.
    model_name : str, optional
        Model name for the result.
    reference : dict, optional
        Reference columns for ``summary()`` (``{"truth": {...}}``).
    time_response : bool
        Simulate the fitted model over the record for the time-domain
        ``outputs`` and ``residuals`` of the result (Figs. 10–11).
    warn : bool
        Warn when not converged.
    servo_inputs : sequence, optional
        Per input, the :class:`~sidlib.actuator.Servo` it was computed
        through from a held command, or False
        (:func:`~sidlib.estimation.common.servo_inputs`, which
        :func:`~sidlib.estimation.estimate` passes; True: its course is
        known otherwise, left out): the check of the input's reading
        (``info["intersample_shift"]``) reads such an input by the servo's
        course between samples instead of linear.

    Returns
    -------
    sidlib.results.EstimationResult
        ``method="fdoe"``; ``info["intersample_shift"]``: how far reading
        the inputs linear between samples instead of cubic would move each
        estimate, in its standard errors (a :class:`~sidlib.exceptions.FitWarning`
        and ``info["intersample"]`` past
        :data:`~sidlib.estimation.common.INTERSAMPLE_SHIFT`).

    Raises
    ------
    EstimationError
        Bad sizes or names.
    IdentifiabilityError
        Singular information matrix at the solution.

    Examples
    --------
    A transfer-function model ``q/η = (b1 s + b0) e^{-sτ} / (s² + a1 s + a0)``
    fitted to a noisy record:

    >>> import numpy as np, sidlib as sid
    >>> tf = sid.models.transfer_function_model(
    ...     "q_eta", ["b1", "b0"], ["a1", "a0"], input="eta", output="q", delay="tau")
    >>> truth = {"b1": -2.0, "b0": -3.0, "a1": 3.8, "a0": 52.0, "tau": 0.3}
    >>> t = np.arange(0, 12, 0.01)
    >>> cmd = sid.inputs.multistep("3-2-1-1", t, pulse_width_s=0.3, amplitude=0.05)
    >>> eta = sid.actuator.PAPER_SERVO.simulate(t, cmd)       # elevator [rad]
    >>> q = tf.simulate(t, eta[None], truth)[0]
    >>> q = q + np.random.default_rng(0).normal(0, 2e-4, t.size)
    >>> r = sid.estimation.fdoe(t, eta[None], q[None], tf)    # starts from fdee
    >>> r.params.round(1).to_dict()
    {'b1': -2.0, 'b0': -3.0, 'a1': 3.8, 'a0': 51.9, 'tau': 0.3}
    """
    if model is None:
        raise EstimationError("fdoe needs a model")
    if data is None:
        data = frequency_data(t_s, u, z, model, band_hz=band_hz, df_hz=df_hz)
    warned = warn and not boundary and warn_unless_at_rest(data, model, "fdoe")
    free = list(model.free_names if free is None else free)
    pm = ParamMap(model, free)
    started = "fdee"
    if start is None or (isinstance(start, str) and start == "fdee"):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                ee_fit, _ = equation_error_fit(pm, data, on_singular="warn", warn=False,
                                               with_covariance=False,     # its estimates only
                                               refined_start=start is None)
        except StructureError as e:
            if start is not None:           # asked for by name: say why not
                raise
            # equation error cannot see this model's states (an output such as n_z
            # with a parameter in C): its own starting values, as "nominal" would
            started = f"nominal ({e})"
            start = None
        else:
            start = dict(zip(pm.names, ee_fit.theta))
    elif isinstance(start, str) and start == "nominal":
        start = None
    elif hasattr(start, "params"):
        start = start.params
    th0 = pm.start(start)
    names = list(pm.names)
    lo, hi = pm.lower.copy(), pm.upper.copy()
    n = pm.m.n_states
    if boundary:
        extra = [f"x0_{s}" for s in pm.m.states] + [f"xT_{s}" for s in pm.m.states]
        names += extra
        th0 = np.concatenate([th0, np.zeros(2 * n)])
        lo = np.concatenate([lo, np.full(2 * n, -np.inf)])
        hi = np.concatenate([hi, np.full(2 * n, np.inf)])
    jacobian, residuals = _fdoe_problem(pm, data, boundary)
    prob = mle.MLProblem(residuals=residuals, jacobian=jacobian, names=names, lower=lo,
                             upper=hi, complex_residuals=True)
    fit = mle.minimize_ml(prob, th0, tol=tol, max_iter=max_iter, on_singular=on_singular,
                              warn=warn)
    res = frequency_result(fit, names, pm, data, model, method="fdoe", name=name,
                           model_name=model_name, reference=reference,
                           time_response=time_response, n_model=len(pm.names),
                           end_terms=None if boundary else
                           _end_sensitivity(pm, data, fit.theta, jacobian.resp),
                           input_change=_output_change(
                               jacobian.resp, fit.theta[:len(pm.names)], data, servo_inputs,
                               None if boundary else data.Z - fit.v))
    if started != "fdee":
        res.info["start"] = started
    if warn and not boundary and not warned:
        warn_if_end_terms_matter(res, "fdoe")
    if warn:
        warn_if_intersample_matters(res, "fdoe", getattr(data.transform, "dt", float("nan")),
                                    servo_inputs)
    return res
