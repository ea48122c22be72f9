"""Time-domain output error for linear and user-written nonlinear models.

The model output ``y(t, θ)`` is simulated over the record and the residuals
``v = z − y`` of every output are minimised in the maximum-likelihood sense
by the shared modified Newton–Raphson core (:mod:`sidlib.mle`), with the noise
variances re-estimated from the residuals.  Two kinds of model are accepted:

* a :class:`sidlib.models.LinearModel` (the rig models, transfer functions),
  simulated by the exact first-order-hold discretisation, input delays
  included;
* a :class:`sidlib.models.NonlinearModel`: state derivative ``f(x, u, p)`` and output
  ``h(x, u, p)`` written by the user in numpy, integrated by a fixed-step
  fourth-order Runge–Kutta at the data rate, inputs interpolated linearly
  (midpoint values for the two middle stages).

Initial states and output biases can be estimated as nuisance parameters
(named ``x0_<state>`` and ``bias_<output>``).  The trajectory of a nonlinear
model and its sensitivities come together from Newton's method on all samples
at once (:func:`sidlib.models.rk4_newton`): the one-step RK4 maps and their
finite-difference derivatives are evaluated at every sample in one batched
call of the model function and the corrections and sensitivities chained
along the trajectory, ``S_{k+1} = Φ_k S_k + Γ_k``; each fit iteration starts
from the last trajectory moved by its sensitivities, so one or two Newton
iterations reach the RK4 solution to rounding.  The sequential integration
(the model function called on Python floats) is the fall-back.
(``sensitivities="batch"`` instead integrates all perturbed parameter sets
together.)  So the model functions must be written in numpy broadcast style
(see :class:`sidlib.models.NonlinearModel`, which shows how to write
one and fit it).  The standard errors are reported both as the
conventional Cramér–Rao bounds and corrected for coloured residuals, which
is what real residuals need.

The correction
--------------
The estimate's error is to first order ``−M⁻¹ Gᵀ W v``, so its covariance is
the sandwich ``M⁻¹ Gᵀ W Σ_vv W G M⁻¹`` and the work is in ``Σ_vv``, which
has to come from residuals the fit has already absorbed power from (``Gᵀ W
v̂ = 0``: the gust excites the aircraft's own mode, and the fit takes part
of the response for a parameter change).  Three estimates, and the default
for a linear model, ``colored="larger"``, the larger of the first two
parameter by parameter (why: "Which to use" below):

* ``colored="process-noise"``
  (:func:`sidlib.mle.process_noise_residual_covariance`): at the truth the
  residuals are the model's own response to the process noise plus the
  measurement noise, so that is their model: a first-order gust into
  every state equation (intensities and correlation time unknown) through
  the fitted ``A`` and ``C``, and white noise per output, estimated by
  restricted maximum likelihood (REML), which uses only the residuals'
  part orthogonal to the sensitivities and so is not fooled by the
  absorption.  The REML sees about 100 samples per output, each a random
  fraction of a step away from a regular grid, so that content faster than
  the gust (the rig's 8 Hz structural vibration) is uncorrelated between
  them and taken for measurement noise instead of aliasing into a slow,
  gust-like wave.  In the sandwich the measurement noise is white in the
  sensitivities' band at the level the residuals show just above it (a
  vibration's variance is not spread into the band), and what it is
  above.  The sandwich is evaluated at the weights the fit has on
  average under that model (a record's own weights, from a few
  low-frequency cycles, scatter by two orders of magnitude on roll).  A
  gust that does not explain the residuals significantly better than white
  noise (likelihood ratio at 5 %) is dropped, and the bound is then the
  autoregressive one;
* ``colored="autoregressive"``, the default for a
  :class:`~sidlib.models.NonlinearModel`
  (:func:`sidlib.mle.autoregressive_residual_covariance`): a vector
  autoregression of all outputs (den Haan & Levin's VARHAC, run from rest
  over the record), every lag kept, with a parametric bootstrap for the
  absorbed power;
* ``colored="morelli-klein"`` (:func:`sidlib.mle.colored_residual_covariance`):
  Morelli & Klein's lag-window sum of the sample autocorrelations.

Measured (issue 13; ``benchmarks/tdoe_gust_bounds.py``, the rig models
under a 0.5 s first-order gust entering like the stiffness state, 12 s
3-2-1-1, 100 records; mean corrected s.e. / scatter of the estimates):

======================  ==========  =============  ==============  =============
case                    larger      process-noise  autoregressive  Morelli–Klein
======================  ==========  =============  ==============  =============
pitch, 0.4 m/s          0.95–1.09   0.91–1.03      0.91–1.03       0.81–0.98
yaw, 0.4 m/s            0.98–1.17   0.94–1.11      0.82–0.92       0.62–1.01
roll, 0.03 rad/s        1.15–1.22   1.11–1.19      0.52–0.81       0.39–0.67
roll, 0.1 rad/s         0.89–1.20   0.85–1.17      0.47–0.69       0.29–0.49
roll, 0.4 rad/s         1.43–3.03   1.34–2.80      0.95–2.18       0.57–1.19
======================  ==========  =============  ==============  =============

(seed 11; with seed 12, roll at 0.1 rad/s 1.14–1.28 larger, 1.08–1.23
process-noise, and yaw 0.97–1.35 and 0.92–1.29; the plain bounds are
0.05–0.42.)  Why the other two fall short:

* the *exact* linearised sandwich (``Σ_vv`` from the gust model) is
  0.93–1.05 of the scatter for pitch and yaw and, at the fit's mean
  weights, 0.96–1.01 for roll under 0.03 rad/s (``tdoe_gust_bounds.py
  --case roll --gust 0.03 --exact``): where the estimates are near
  Gaussian, first-order theory holds and only the estimate of ``Σ_vv`` can
  be at fault;
* Morelli–Klein's window is not the cause of its shortfall (all lags
  untapered are no better, yaw n_r 0.65 of the exact bound): a 3 s residual
  correlation in a 12 s record is beyond a window, and the absorbed power
  is gone from the sample autocorrelations;
* the autoregression on the truth-level residuals gives 0.92–1.0 of the
  exact bound, on the fitted ones 0.70–0.92, and the bootstrap restores
  most of the absorbed power on pitch and yaw but not on roll: the roll
  angle integrates the gust, the fitted roll-angle residual keeps about
  60 % of the true power, and a short-record autoregression does not
  extrapolate the drift into the sensitivities' directions.  The
  structural model does: the drift's shape is the model's own.  The same
  absorption misweights the fit (with the noise variances held at their
  true values, ``noise_var=``, the roll estimates scatter 1.3–1.4 times
  less; ``--fixed-noise``);
* at 0.4 rad/s the roll angle wanders by 67 deg (median over the records,
  up to 170 deg; 17 deg at 0.1 rad/s, which is the drift of the virtual
  rig's own 1 % turbulence, see :mod:`sidlib.rig`): the estimates are
  heavy-tailed (excess kurtosis up to 33; the five largest of 100 records
  hold 24–90 % of the variance), a ratio of standard deviations does not
  measure a bound there, and every linearised bound is pessimistic for
  l_p and l_xi.  For such records use fem with the gust as a state
  (0.91–0.99 of the scatter on the same 0.4 rad/s records,
  :mod:`sidlib.estimation.filter_error`), or fdoe, whose band leaves out
  the drift.

Which to use.  The default.  Under turbulence on a model with a neutral
mode (roll: no stiffness) the autoregression is half the scatter and the
process-noise bound honest; on the virtual rig's quiet roll doublet it is
the other way round (the residuals are the IMU's attitude-filter error,
correlated with the gyro's noise, which the autoregression sees and the
gust model does not).  Neither failure shows in the record, so the default
takes the larger of the two for each parameter, at the price of a few per
cent where they agree.  On the rig's records
(``benchmarks/tdoe_rig_turbulence.py``, gyros corrected by the
compatibility check, 100 seeds; s.e. / scatter; turbulent: the rig's 0.9 %
tunnel turbulence):

=========================  ==========  =============  ==============
rig record                 larger      process-noise  autoregressive
=========================  ==========  =============  ==============
pitch 3-2-1-1, turbulent   1.04–1.17   1.01–1.13      0.95–1.10
yaw 3-2-1-1, turbulent     1.15–1.30   1.10–1.28      0.90–1.16
roll doublet, turbulent    0.97–1.16   0.93–1.07      0.81–0.98
pitch 3-2-1-1, quiet       0.83–1.24   0.80–1.21      0.76–1.13
yaw 3-2-1-1, quiet         1.06–1.78   1.06–1.78      0.74–1.39
roll doublet, quiet        0.89–1.22   0.66–1.22      0.82–0.89
=========================  ==========  =============  ==============

The quiet yaw records' n_r is pessimistic: the process-noise model takes
their slow attitude error for a 4 s gust into r'.  With regularly spaced
REML samples and the measurement noise white over the whole band, the
quiet pitch records gave 1.24–2.30 (the vibration aliased into a gust).  A
model of the sensors' own coloured errors beside the gust (a stationary
Gauss–Markov or Matérn error per output, tried) fixed the quiet roll
doublet (0.78–0.85) but doubled the quiet yaw and pitch V_T bounds (up to
2.3): an error per output cannot carry the attitude filter's error into the
rates as the filter does.  Nor did a vector autoregression of the
residuals less the gust's best linear prediction (12 quiet roll records:
l_xi 0.62 against 0.60).

The trim.  :func:`sidlib.estimate` takes every signal about its trim (the
mean before the input starts), and that mean's noise is an offset on every
sample, the same on all of them, which no model of the residuals' colour
sees.  The corrected bounds add its covariance
(:func:`sidlib.mle.trim_offset_covariance`, ``info["trim_samples"]``).  A
generic short period with two surfaces moved together (correlation 0.95, 50
trim samples, white noise, 30 seeds) had corrected s.e. / scatter 0.62-0.74
for the four control derivatives without it and 0.90-1.02 with it;
``info["trim"]`` notes such a case.  Estimated output biases (``bias=``)
remove the offset and give smaller errors (s.e. / scatter 0.99-1.07 there,
scatter 0.65 times).  On the rig's records (the table above, 100 seeds)
it raises the larger bound by at most 3 % on pitch and yaw, quiet or
turbulent, and on the roll doublet by 1-14 % (l_p 1.22 to 1.39 quiet,
tau_xi 0.94 to 1.15): the roll angle's slow attitude-filter error sets the
offset there, and the part of it that the residuals' colour already holds
is taken back only in part.  A doublet's response integrates to nothing, so
a generic doublet is blind to the trim.

References
----------
Klein, V. and Morelli, E. A., *Aircraft System Identification*, AIAA 2006,
ch. 6 (output error) and sec. 6.5 (coloured residuals); Morelli, E. A. and
Klein, V., J. Guidance, Control, and Dynamics 20(1), 1997; den Haan, W. J.
and Levin, A. T., "A practitioner's guide to robust covariance matrix
estimation", *Handbook of Statistics* 15, 1997; Patterson, H. D. and
Thompson, R., Biometrika 58(3), 1971 and Harville, D. A., J. American
Statistical Association 72(358), 1977 (REML).
"""

from __future__ import annotations

import warnings

import numpy as np

from .. import mle
from .._threads import single_blas_thread
from ..exceptions import EstimationError, FitWarning
from ..models import (NonlinearModel, delay_inputs, rk4_newton, rk4_scalar, rk4_simulate,
                      simulate_linear_batch)
from .common import (ParamMap, as_record, build_result, coloured_residuals_note, start_mapping,
                     trim_mask, unstable_eigenvalue)

__all__ = ["tdoe"]


def _noise_var(noise_var, model):
    """The fixed noise variances of ``tdoe(noise_var=...)``, checked; None to estimate them."""
    if noise_var is None:
        return None
    s = np.asarray(noise_var, float).ravel()
    outputs = list(model.outputs)
    if s.size != len(outputs):
        raise EstimationError(f"noise_var: {s.size} values for the {len(outputs)} outputs "
                              f"{outputs}")
    if not np.all(np.isfinite(s) & (s > 0)):
        raise EstimationError(f"noise_var: variances must be positive and finite, got "
                              f"{s.tolist()}")
    return s


class _TimeProblem:
    """Residuals of a time-domain output-error fit, batched over parameter sets."""

    def __init__(self, model, t, U, Z, free, *, x0=None, estimate_x0=(), bias=()):
        self.model, self.t, self.U, self.Z = model, t, U, Z
        self.linear = not isinstance(model, NonlinearModel)
        for arg, names, pool in (("estimate_x0", estimate_x0, model.states),
                                 ("bias", bias, model.outputs)):
            if isinstance(names, bool):            # list(True): "'bool' object is not iterable"
                raise EstimationError(f"{arg} must be a list of names, e.g. {list(pool)[:2]}, "
                                      f"got {names!r}")
        # one name alone is a list of one (list("alpha") would be its letters)
        self.x0_names = [estimate_x0] if isinstance(estimate_x0, str) else list(estimate_x0)
        self.bias_names = [bias] if isinstance(bias, str) else list(bias)
        states = list(model.states)
        outputs = list(model.outputs)
        for s in self.x0_names:
            if s not in states:
                raise EstimationError(f"estimate_x0: {s!r} is not a state of {model.name} ({states})")
        for o in self.bias_names:
            if o not in outputs:
                raise EstimationError(f"bias: {o!r} is not an output of {model.name} ({outputs})")
        self.x0_idx = [states.index(s) for s in self.x0_names]
        self.bias_idx = [outputs.index(o) for o in self.bias_names]
        if self.linear:
            self.pm = ParamMap(model, free)
            self.model_free = self.pm.names
            base_x0 = np.zeros(len(states)) if x0 is None else np.asarray(x0, float)
        else:
            unknown = [k for k in free if k not in model.params]
            if unknown:
                raise EstimationError(f"unknown parameters {unknown} of {model.name}")
            self.model_free = list(free)
            base_x0 = model.initial_state(Z) if x0 is None else np.asarray(x0, float)
        self.base_x0 = base_x0
        self._traj = None        # (theta, X, S) of the last nonlinear trajectory
        self._last = None        # (theta bytes, v, dv) of the last jacobian call
        self.names = (self.model_free + [f"x0_{s}" for s in self.x0_names]
                      + [f"bias_{o}" for o in self.bias_names])
        self.n_model = len(self.model_free)

    def start(self, start):
        th = np.zeros(len(self.names))
        if self.linear:
            th[:self.n_model] = self.pm.start(start)
        else:
            p = dict(self.model.params)
            p.update({k: v for k, v in start_mapping(start).items() if k in p})
            th[:self.n_model] = [p[k] for k in self.model_free]
        extra = start_mapping(start)
        for i, s in enumerate(self.x0_names):
            th[self.n_model + i] = extra.get(f"x0_{s}", self.base_x0[self.x0_idx[i]])
        for i, o in enumerate(self.bias_names):
            th[self.n_model + len(self.x0_names) + i] = extra.get(f"bias_{o}", 0.0)
        return th

    def bounds(self):
        lo = np.full(len(self.names), -np.inf)
        hi = np.full(len(self.names), np.inf)
        if self.linear:
            lo[:self.n_model], hi[:self.n_model] = self.pm.lower, self.pm.upper
        return lo, hi

    def typical(self, th0):
        typ = np.maximum(np.abs(th0), 1e-2)
        if self.n_model < len(typ):
            zs = np.maximum(np.std(self.Z, axis=1), 1e-6)
            for i, o in enumerate(self.bias_idx):
                typ[self.n_model + len(self.x0_names) + i] = max(abs(th0[self.n_model + len(self.x0_names) + i]), zs[o])
            for i in range(len(self.x0_names)):
                typ[self.n_model + i] = max(abs(th0[self.n_model + i]), 1e-3)
        return typ

    def outputs(self, thetas):
        nb = thetas.shape[0]
        x0 = np.repeat(self.base_x0[None, :], nb, axis=0)
        for i, j in enumerate(self.x0_idx):
            x0[:, j] = thetas[:, self.n_model + i]
        th_m = thetas[:, :self.n_model]
        if self.linear:
            mats = [self.pm.matrices(th) for th in th_m]
            A, B, C, D = (np.stack([mm[k] for mm in mats]) for k in range(4))
            taus = [self.pm.delays(th) for th in th_m]
            if any(np.any(tt) for tt in taus):
                U = np.stack([delay_inputs(self.t, self.U, tt) for tt in taus])
            else:
                U = self.U
            Y = simulate_linear_batch(A, B, C, D, self.t, U, x0)
        else:
            p = {k: np.full(nb, v) for k, v in self.model.params.items()}
            for i, k in enumerate(self.model_free):
                p[k] = th_m[:, i].copy()
            X = rk4_simulate(self.model.f, self.t, self.U, x0.T.copy(), p)
            Y = np.moveaxis(self.model.outputs_of(X, self.U, p), -1, 0)   # (nb, r, N)
        for i, o in enumerate(self.bias_idx):
            Y[:, o] += thetas[:, self.n_model + len(self.x0_names) + i][:, None]
        return Y

    def residuals(self, thetas):
        return self.Z[None] - self.outputs(thetas)

    def _params(self, th):
        p = dict(self.model.params)
        for i, k in enumerate(self.model_free):
            p[k] = float(th[i])
        return p

    def jacobian(self, th):
        """Residuals and sensitivities of a nonlinear model.

        The RK4 trajectory and its sensitivities come together from Newton's
        method over all samples at once (:func:`sidlib.models.rk4_newton`),
        started from the last trajectory moved by its sensitivities (the
        first time from the sequential integration); the sequential
        integration also whenever Newton does not converge."""
        key = th.tobytes()
        if self._last is not None and self._last[0] == key:
            return self._last[1].copy(), self._last[2].copy()
        p = self._params(th)
        x0 = self.base_x0.copy()
        for i, j in enumerate(self.x0_idx):
            x0[j] = th[self.n_model + i]
        f, t, U = self.model.f, self.t, self.U
        n, N, P = len(x0), t.size, len(self.names)
        npar = self.n_model
        S0 = np.zeros((n, P))
        for i, j in enumerate(self.x0_idx):
            S0[j, npar + i] = 1.0
        h_p = 1e-6 * np.maximum(np.abs(th[:npar]), self.typ[:npar])
        if self._traj is not None:
            # the last trajectory moved by its sensitivities: off by O(dtheta**2)
            th_prev, X_prev, S_prev = self._traj
            move = np.einsum("knp,p->nk", S_prev, th - th_prev)
            guess = X_prev + move
            scale = np.maximum(np.max(np.abs(X_prev), axis=1), 1e-3)
            full_first = float(np.max(np.abs(move) / scale[:, None])) <= 1e-4
        else:
            # the measured outputs that are states, the initial state elsewhere
            guess = np.repeat(x0[:, None], N, axis=1)
            if self.model.h is None:
                for i, o in enumerate(self.model.outputs):
                    guess[self.model.states.index(o)] = self.Z[i]
            scale = np.maximum(np.max(np.abs(guess), axis=1), 1e-3)
            full_first = False
        guess[:, 0] = x0
        h_x = 1e-6 * scale
        X, S = rk4_newton(f, t, U, guess, p, self.model_free, h_x, h_p, S0,
                          full_first=full_first, max_iter=12 if self._traj is not None else 8)
        if X is None:
            X = rk4_scalar(f, t, U, x0, p)
            if X is None:                      # f does not take floats: the array path
                X = rk4_simulate(f, t, U, x0[:, None], {k: np.array([v]) for k, v in p.items()})[..., 0]
            h_x = 1e-6 * np.maximum(np.max(np.abs(X), axis=1), 1e-3)
            if np.all(np.isfinite(X)):
                X, S = rk4_newton(f, t, U, X, p, self.model_free, h_x, h_p, S0, full_first=True)
            if X is None or S is None:         # diverged: residuals not finite, step refused
                nan = np.full((len(self.model.outputs), N), np.nan)
                return nan, np.full(nan.shape + (P,), np.nan)
        self._traj = (th.copy(), X, S)
        pb = {k: np.array([v]) for k, v in p.items()}
        Y = self.model.outputs_of(X[:, :, None], self.U, pb)[..., 0]        # (r, N)
        if self.model.h is None:
            idx = [self.model.states.index(o) for o in self.model.outputs]
            dY = np.moveaxis(S[:, idx, :], 0, 1)                           # (r, N, P)
        else:
            dY = self._output_sensitivity(X, S, p, th)
        for i, o in enumerate(self.bias_idx):
            Y[o] += th[self.n_model + len(self.x0_names) + i]
            dY[o, :, self.n_model + len(self.x0_names) + i] = 1.0
        v, dv = self.Z - Y, -dY
        self._last = (key, v, dv)
        return v.copy(), dv.copy()

    def _output_sensitivity(self, X, S, p, th):
        """dy/dθ = ∂h/∂x S + ∂h/∂θ by central differences of h, all samples at once."""
        n = X.shape[0]
        npar = self.n_model
        m = 2 * (n + npar)
        scale = np.maximum(np.max(np.abs(X), axis=1), 1e-3)
        h_x = 1e-6 * scale
        h_p = 1e-6 * np.maximum(np.abs(th[:npar]), self.typ[:npar])
        xs = np.repeat(X[:, :, None], m, axis=2)
        for i in range(n):
            xs[i, :, 2 * i] += h_x[i]
            xs[i, :, 2 * i + 1] -= h_x[i]
        pb = {k: np.full(m, v) for k, v in p.items()}
        for j, k in enumerate(self.model_free):
            pb[k][2 * (n + j)] += h_p[j]
            pb[k][2 * (n + j) + 1] -= h_p[j]
        Yp = self.model.outputs_of(xs, self.U, pb)                        # (r, N, m)
        D = Yp[:, :, 0::2] - Yp[:, :, 1::2]
        Hx = D[:, :, :n] / (2 * h_x)
        Hp = D[:, :, n:] / (2 * h_p)
        dY = np.einsum("rkn,knp->rkp", Hx, S)
        dY[:, :, :npar] += Hp
        return dY


#: Share of a parameter's corrected variance from the trim's error beyond which it is noted.
TRIM_SHARE = 0.5


def _trim_note(cov_t, cov_c, names, n_trim, n_model):
    """What to say when the trim's error is most of a model parameter's corrected variance."""
    with np.errstate(all="ignore"):
        share = np.diagonal(cov_t)[:n_model] / np.diagonal(cov_c)[:n_model]
    worst = [i for i in np.argsort(-np.nan_to_num(share)) if share[i] > TRIM_SHARE][:3]
    if not worst:
        return None
    return ("the trim's mean (" + f"{n_trim} samples before the input) is uncertain: its error is "
            + ", ".join(f"{100 * share[i]:.0f} % of the corrected variance of {names[i]}"
                        for i in worst)
            + " (included in std_error_corrected); a longer trim, or estimated output "
            "biases (bias=[...], --bias OUTPUT ...), would give smaller errors")


@single_blas_thread
def tdoe(t_s, u, z, model, *, start=None, free=None, x0=None, estimate_x0=(), bias=(),
         tol=1e-6, max_iter=50, colored=True, max_lag="auto", on_singular="raise",
         name="", model_name=None, units=None, reference=None, fd_step=1e-5, warn=True,
         sensitivities="linearised", noise_var=None, trim=None):
    """Time-domain output-error estimation (linear or nonlinear model).

    Parameters
    ----------
    t_s : array_like, shape (N,), s
        Uniform sample times.
    u : array_like, shape (n_inputs, N)
        Inputs in SI units (rad for surfaces), in the model's input order.
    z : array_like, shape (n_outputs, N)
        Measured outputs in SI units, in the model's output order.
    model : LinearModel or NonlinearModel
        The model; its nominal values are the default starting values.
    start : mapping or EstimationResult, optional
        Starting values by name (model parameters, ``x0_<state>``,
        ``bias_<output>``).
    free : list of str, optional
        Model parameters to estimate (default: the model's free ones).
    x0 : array_like, shape (n_states,), optional
        Initial state (SI); default zeros for a linear model, first measured
        outputs for a nonlinear one.
    estimate_x0 : sequence of str
        States whose initial value is estimated (nuisance parameters).
    bias : sequence of str
        Outputs given an estimated constant bias (nuisance parameters).
    tol : float
        Relative cost change for convergence (paper's rule).
    max_iter : int
        Iteration limit.
    colored : bool or {"larger", "process-noise", "autoregressive", "morelli-klein"}
        Also compute the coloured-residual correction of the bounds
        (``result.info["corrected_bounds"]`` says which one it is).
        ``True`` (default): ``"larger"`` for a linear model,
        ``"autoregressive"`` for a :class:`~sidlib.models.NonlinearModel`.
        ``"larger"`` is the larger of the next two, parameter by parameter
        (:func:`sidlib.mle.larger_covariance`; the process-noise bound's
        correlations): each is honest where its model of the residuals holds,
        and a record does not say which.
        ``"process-noise"`` models the residuals as the fitted model's
        response to a first-order gust in its state equations plus
        measurement noise, the gust estimated by restricted maximum
        likelihood from the fitted residuals
        (:func:`sidlib.mle.process_noise_residual_covariance`; linear models
        only): honest under gusts on every rig model, roll included, short
        (0.66) on the quiet rig's roll doublet, whose residuals are its IMU's
        errors; where no gust explains the residuals it gives way to the
        autoregression.
        ``"autoregressive"`` models them as a vector autoregression, with a
        bootstrap correction for the power the fit absorbs
        (:func:`sidlib.mle.autoregressive_residual_covariance`), optimistic
        (0.5-0.8) on a neutral mode (roll) under gusts;
        ``"morelli-klein"`` is the lag-window sum of Morelli & Klein
        (:func:`sidlib.mle.colored_residual_covariance`), optimistic by up
        to 1.6 on the yaw rig model under gusts (see the module docstring);
        ``False`` for none.
    max_lag : "auto", int or None
        ``colored="morelli-klein"`` only: the largest
        residual-autocorrelation lag in the correction (see
        :func:`sidlib.mle.colored_residual_covariance`;
        ``None`` for all lags as in Morelli & Klein).
    on_singular : {"raise", "warn"}
        Singular information matrix handling (see
        :func:`sidlib.estimation.mle.covariance`).
    name : str
        Name of the record (for the result).
    model_name : str, optional
        Name for the result (default ``model.name``).
    units : dict, optional
        Parameter units for the result.
    reference : dict, optional
        Reference values (e.g. ``{"truth": {...}}``) shown by ``summary()``.
    fd_step : float
        Relative finite-difference step.
    warn : bool
        Warn when not converged.
    sensitivities : {"linearised", "batch"}
        Nonlinear models: ``"linearised"`` (default) solves for the RK4
        trajectory by Newton's method on all samples at once and obtains the
        output sensitivities from the one-step RK4 maps differentiated at
        all samples at once (one big batched call) and chained,
        ``S_{k+1} = Φ_k S_k + Γ_k`` (:func:`sidlib.models.rk4_newton`);
        ``"batch"`` integrates all
        perturbed parameter sets together (central differences).  Both give
        the derivatives of the same RK4 discretisation.  Linear models always
        use the batched exact discretisation.
    noise_var : array_like, shape (n_outputs,), optional
        Known noise variances of the outputs (output units squared), held
        fixed: the fit is then weighted least squares with those weights.
        By default they are re-estimated from the residuals at every
        iteration (Eq. 21), the maximum-likelihood estimator.
    trim : array_like of bool, shape (N,), optional
        The samples whose mean was subtracted from the outputs (the trim
        before the input; :func:`sidlib.estimate` passes it when it
        detrends).  That mean's error is a constant offset on every sample,
        which the corrected bounds then include
        (:func:`sidlib.mle.trim_offset_covariance`; ``info["trim_samples"]``
        says how many); ``info["trim"]`` notes when it is most of a model
        parameter's corrected variance.

    Returns
    -------
    sidlib.results.EstimationResult
        ``method="tdoe"``; ``std_errors`` conventional, ``std_errors_corrected``
        for coloured residuals; time-domain ``residuals``/``outputs``/``measured``;
        ``band_hz`` is ``(0, Nyquist)``, every frequency of the record.

    Raises
    ------
    EstimationError
        On inconsistent data and model sizes or unknown names; when the
        model is unstable (an eigenvalue of A with positive real part) at the
        starting values or at the solution, or its simulated response
        diverges — output error cannot identify an unstable system, the
        message points to :func:`sidlib.estimation.fem`.  From a stable
        start tdoe can converge to a stable, wrong model of an unstable
        aircraft flown under feedback: :func:`sidlib.estimate` compares its
        fit with its unstable fdoe start and refuses then.
    IdentifiabilityError
        When the information matrix is singular at the solution.

    Notes
    -----
    Implements the output-error method of Klein & Morelli ch. 6 with the
    modified Newton–Raphson of Eqs. 22–23 and S_vv from Eq. 21.
    """
    if colored is True:       # both models of the residuals where the model allows both
        colored = "autoregressive" if isinstance(model, NonlinearModel) else "larger"
    if colored not in (False, None, "autoregressive", "morelli-klein", "process-noise", "larger"):
        raise EstimationError(f"colored must be True, False, 'larger', 'process-noise', "
                              f"'autoregressive' or 'morelli-klein', got {colored!r}")
    if colored in ("process-noise", "larger") and isinstance(model, NonlinearModel):
        raise EstimationError(f"colored={colored!r} needs a linear model (its state and "
                              "output matrices carry the gust to the residuals); for a "
                              "NonlinearModel use colored='autoregressive'")
    t, U, Z = as_record(t_s, u, z, model)
    if free is None:
        free = model.free_names
    prob = _TimeProblem(model, t, U, Z, list(free), x0=x0, estimate_x0=estimate_x0, bias=bias)
    th0 = prob.start(start)

    if sensitivities not in ("linearised", "batch"):
        raise EstimationError(f"sensitivities must be 'linearised' or 'batch', got "
                              f"{sensitivities!r}")
    lo, hi = prob.bounds()
    prob.typ = prob.typical(th0)
    jac = prob.jacobian if not prob.linear and sensitivities == "linearised" else None

    def refuse_unstable(th, where, y=None):
        # output error simulates open loop: an unstable model's response diverges and the
        # fit drifts to a stable, confidently wrong answer (issue 13), so refuse it
        worst = (unstable_eigenvalue(prob.pm.matrices(th[:prob.n_model])[0])
                 if prob.linear else None)
        if worst is not None:
            raise EstimationError(
                f"tdoe: the model is unstable at the {where} (eigenvalue "
                f"{worst:.3g} 1/s); output error cannot identify an unstable "
                "system because its simulated response diverges: use method='fem' (the "
                "filter-error method), or start from stable values if the aircraft is "
                "stable")
        if y is None:
            with np.errstate(all="ignore"):
                y = prob.outputs(th[None])[0]
        zmax = float(np.max(np.abs(Z))) or 1.0
        if not np.all(np.isfinite(y)) or float(np.max(np.abs(y))) > 1e3 * zmax:
            raise EstimationError(
                f"tdoe: the simulated response diverges at the {where} (largest output "
                f"{float(np.max(np.abs(y))):.3g} against {zmax:.3g} measured); output error "
                "cannot fit an unstable system: use method='fem' (the filter-error method)")

    # the starting point's outputs: from the sensitivity call minimize_ml repeats (cached)
    refuse_unstable(th0, "starting values", None if jac is None else Z - jac(th0)[0])
    mp = mle.MLProblem(residuals=prob.residuals, jacobian=jac, names=prob.names, lower=lo,
                           upper=hi, typical=prob.typ, fd_step=fd_step)
    fit = mle.minimize_ml(mp, th0, tol=tol, max_iter=max_iter, on_singular=on_singular,
                              warn=warn, s_vv=_noise_var(noise_var, model))
    refuse_unstable(fit.theta, "solution", Z - fit.v)   # fit.v: residuals at fit.theta
    cov_c = None
    if colored == "autoregressive" and not fit.unidentifiable:
        cov_c = mle.autoregressive_residual_covariance(fit.v, fit.dv, fit.s, fit.cov)
    elif colored == "morelli-klein" and not fit.unidentifiable:
        cov_c = mle.colored_residual_covariance(fit.v, fit.dv, fit.s, fit.cov, max_lag=max_lag)
    elif colored in ("process-noise", "larger") and not fit.unidentifiable:
        A, _, C, _ = prob.pm.matrices(fit.theta[:prob.n_model])
        try:
            cov_c, pn = mle.process_noise_residual_covariance(
                fit.v, fit.dv, fit.s, fit.cov, A, C, float(t[1] - t[0]), full_output=True)
        except np.linalg.LinAlgError as e:    # a degenerate record: say so, use the VAR
            warnings.warn(f"tdoe: the process-noise model of the residuals failed ({e}); the "
                          "corrected bounds are the autoregressive ones", FitWarning,
                          stacklevel=2)
            pn = None
        if pn is None or not pn["gust"]:
            # no gust through the model explains the residuals: what colour they have
            # (sensor dynamics, a structural mode) is the autoregression's to measure
            colored = "autoregressive"
            cov_c = mle.autoregressive_residual_covariance(fit.v, fit.dv, fit.s, fit.cov)
        elif colored == "larger":
            cov_c = mle.larger_covariance(
                cov_c, mle.autoregressive_residual_covariance(fit.v, fit.dv, fit.s, fit.cov))
    info = None if cov_c is None else {"corrected_bounds": colored}
    if trim is not None and cov_c is not None:
        cov_t = mle.trim_offset_covariance(fit.v, fit.dv, fit.s, fit.cov, trim_mask(trim, t))
        # the colour note is about the residuals, not the trim
        info["coloured_residuals"] = coloured_residuals_note(fit.cov, cov_c, prob.names)
        cov_c = cov_c + cov_t
        info["trim_samples"] = int(np.sum(trim))
        note = _trim_note(cov_t, cov_c, prob.names, int(np.sum(trim)), prob.n_model)
        if note:
            info["trim"] = note
    Y = Z - fit.v
    return build_result(
        fit, prob.names, method="tdoe", model=model, model_name=model_name, maneuver=name,
        units=units, reference=reference, t=t, Z=Z, Y=Y, output_names=list(model.outputs),
        cov_corrected=cov_c, param_map=prob.pm if prob.linear else None,
        n_model=prob.n_model, band_hz=(0.0, 0.5 / float(t[1] - t[0])), info=info)
